"""Which code a result was measured with, so that two results can be compared only when the
code that defines them is the same.

An evaluation's figures depend on the env (how episodes start and end, contacts, physics), the
robot model and the evaluation loop, not only on the checkpoint: `code_version()` records the
git commit and whether those paths (EVAL_CODE) had uncommitted changes; `same_code(a, b)` says
whether two records ran the same such code (None where it cannot tell).
"""
from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# What an evaluation's numbers depend on besides the checkpoint.
EVAL_CODE = ("leeps_drake", "models", "training/evaluate.py", "training/teacher.py")


def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True)


def git_commit() -> str:
    """HEAD's commit, or "unknown" outside a git checkout."""
    try:
        r = _git("rev-parse", "HEAD")
    except OSError:
        return "unknown"
    return r.stdout.strip() if r.returncode == 0 else "unknown"


def code_version(paths=EVAL_CODE) -> dict:
    """{"commit": HEAD, "dirty": uncommitted changes under `paths`, "paths": paths}."""
    commit = git_commit()
    dirty = True
    if commit != "unknown":
        r = _git("status", "--porcelain", "--", *paths)
        dirty = r.returncode != 0 or bool(r.stdout.strip())
    return {"commit": commit, "dirty": dirty, "paths": list(paths)}


def same_code(a: dict | None, b: dict | None) -> bool | None:
    """Whether records a and b (code_version()) ran the same code under a's paths: None if
    either is missing, unknown or had uncommitted changes, or git cannot tell."""
    if not a or not b or a.get("dirty", True) or b.get("dirty", True):
        return None
    if "unknown" in (a.get("commit"), b.get("commit")):
        return None
    if a["commit"] == b["commit"]:
        return True
    try:
        r = _git("diff", "--quiet", a["commit"], b["commit"], "--", *a.get("paths", EVAL_CODE))
    except OSError:
        return None
    return {0: True, 1: False}.get(r.returncode)
