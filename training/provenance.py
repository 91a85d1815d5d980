"""Which code a result was measured with, so that two results can be compared only when the
code that defines them is the same.

An evaluation's figures depend on the env (how episodes start and end, contacts, physics), the
robot model and the evaluation loop, not only on the checkpoint. `code_version()` records the
git commit, whether those paths (EVAL_CODE) had uncommitted changes, and a digest of what they
hold: Python files by their syntax tree without docstrings (a comment or docstring edit changes
nothing), other files byte for byte. `same_code(a, b)` compares two records' digests (for a
record without one, the digest of its commit's files, if it had no uncommitted changes); None
where it cannot tell.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# What an evaluation's numbers depend on besides the checkpoint: the env and robot, and the
# training modules that evaluate.py and gait.py run or load the checkpoint through.
EVAL_CODE = ("leeps_drake", "models") + tuple(
    f"training/{m}.py" for m in ("evaluate", "gait", "mirror", "teacher", "checkpoint",
                                 "normalizer", "train_config", "ppo", "storage", "optim"))


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True)


def git_commit() -> str:
    """HEAD's commit, or "unknown" outside a git checkout."""
    try:
        r = _git("rev-parse", "HEAD")
    except OSError:
        return "unknown"
    return r.stdout.decode().strip() if r.returncode == 0 else "unknown"


def _canonical(path: str, data: bytes) -> bytes:
    """What of a file counts: a Python file's syntax tree without docstrings, else its bytes."""
    if not path.endswith(".py"):
        return data
    try:
        tree = ast.parse(data)
    except SyntaxError:
        return data
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree).encode()


def _digest(files: dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(path.encode() + b"\0" + hashlib.sha256(_canonical(path, files[path])).digest())
    return h.hexdigest()


def _tracked_files(paths, commit: str | None = None) -> dict[str, bytes] | None:
    """The files under `paths` at `commit`, or as they are in the working tree (tracked and
    untracked ones that git does not ignore)."""
    r = _git("ls-tree", "-r", "--name-only", commit, "--", *paths) if commit else \
        _git("ls-files", "--cached", "--others", "--exclude-standard", "--", *paths)
    if r.returncode != 0:
        return None
    files = {}
    for name in r.stdout.decode().split("\n"):
        if not name or "__pycache__" in name:
            continue
        if commit:
            shown = _git("show", f"{commit}:{name}")
            if shown.returncode != 0:
                return None
            files[name] = shown.stdout
        elif (REPO / name).is_file():
            files[name] = (REPO / name).read_bytes()
    return files


@functools.lru_cache(maxsize=None)
def code_version(paths=EVAL_CODE) -> dict:
    """{"commit": HEAD, "dirty": uncommitted changes under `paths`, "paths": paths, "digest":
    of the files under `paths` (None outside a git checkout)}, taken once per process: call it
    when a tool starts, so that later records in the process keep the code that was imported
    even if the files change meanwhile. (Callers must not modify the dict.)"""
    try:
        commit = git_commit()
        dirty, files = True, None
        if commit != "unknown":
            r = _git("status", "--porcelain", "--", *paths)
            dirty = r.returncode != 0 or bool(r.stdout.strip())
            files = _tracked_files(paths)
    except OSError:
        commit, dirty, files = "unknown", True, None
    return {"commit": commit, "dirty": dirty, "paths": list(paths),
            "digest": None if files is None else _digest(files)}


def _digest_of(record: dict | None, paths) -> str | None:
    """The record's digest of `paths`: its own if it was taken over them, else that of its
    commit's files if it had no uncommitted changes, else None."""
    if not record:
        return None
    if record.get("digest") and list(record.get("paths", ())) == list(paths):
        return record["digest"]
    if record.get("dirty", True) or record.get("commit", "unknown") == "unknown":
        return None
    return _commit_digest(record["commit"], tuple(paths))


@functools.lru_cache(maxsize=None)
def _commit_digest(commit: str, paths: tuple) -> str | None:
    """The digest of `paths` at `commit` (once per process: a comparison asks per group)."""
    try:
        files = _tracked_files(paths, commit)
    except OSError:
        return None
    return None if files is None else _digest(files)


def same_code(a: dict | None, b: dict | None, paths=EVAL_CODE) -> bool | None:
    """Whether records a and b (code_version()) ran the same code under `paths`, docstrings
    and comments aside: None if either has no digest of them and no clean commit to take one
    from."""
    da, db = _digest_of(a, paths), _digest_of(b, paths)
    if da is None or db is None:
        return None
    return da == db
