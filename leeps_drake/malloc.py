"""Which malloc the env worker processes run on.

Drake's SAP step builds and frees its problem every step: malloc 6.7%, free 4.7% and calloc
3.4% of ``Simulator.AdvanceTo``'s py-spy samples on 16 flat envs. With tcmalloc preloaded the
same 16 envs step 1.10-1.29x faster, median 1.15x (benchmarks/results/malloc.txt: 12 pairs of
processes run side by side, tcmalloc ahead in every one; equal pairs differ by 0.94-1.14x), and a training
worker's 24 envs driven by the teacher 1.12-1.26x (4 pairs; physics and tile pouring gain
most). The workers get it through ``LD_PRELOAD`` at spawn, so nothing changes in the learner's
process, and no numbers change: only where memory comes from.

Choices (``TrainRunConfig.malloc``, ``ProcessVecEnv(malloc=...)``):

- ``"auto"``: tcmalloc if the library is installed (Debian: ``apt-get install
  libtcmalloc-minimal4``), else the system malloc, said once on stderr;
- ``"tcmalloc"``: tcmalloc, an error if it is not installed;
- ``"system"``: glibc's malloc.

A process that already has an ``LD_PRELOAD`` (a user's own allocator) passes it on unchanged
under ``"auto"``.
"""
from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

MALLOCS = ("auto", "tcmalloc", "system")
# Where Debian and Ubuntu put libtcmalloc-minimal4 (and gperftools' full library).
TCMALLOC_PATHS = tuple(
    f"/usr/lib/{arch}/{name}"
    for arch in ("x86_64-linux-gnu", "aarch64-linux-gnu")
    for name in ("libtcmalloc_minimal.so.4", "libtcmalloc.so.4")) + (
    "/usr/lib/libtcmalloc_minimal.so.4", "/usr/local/lib/libtcmalloc_minimal.so.4")
_said_missing = False


def check(choice: str) -> None:
    if choice not in MALLOCS:
        raise ValueError(f"unknown malloc {choice!r}; known: {', '.join(MALLOCS)}")


def find_tcmalloc() -> str | None:
    for p in TCMALLOC_PATHS:
        if Path(p).is_file():
            return p
    return None


def preload_for(choice: str) -> str | None:
    """The library to preload in a worker for `choice`, or None for the system malloc."""
    global _said_missing
    check(choice)
    if choice == "system":
        return None
    path = find_tcmalloc()
    if path is None:
        if choice == "tcmalloc":
            raise FileNotFoundError(
                "malloc 'tcmalloc': libtcmalloc_minimal.so.4 not found (apt-get install "
                "libtcmalloc-minimal4), or pass malloc 'system'")
        if not _said_missing:
            print("leeps_drake: tcmalloc not installed, env workers use the system malloc "
                  "(apt-get install libtcmalloc-minimal4: ~1.15x env steps/s)", file=sys.stderr)
            _said_missing = True
    return path


def _wanted(choice: str) -> str | None:
    """The LD_PRELOAD that processes started under `choice` get: under "auto" an inherited one
    passes on unchanged; otherwise `choice`'s library, or None (the system malloc)."""
    inherited = os.environ.get("LD_PRELOAD")
    if choice == "auto" and inherited:
        check(choice)
        return inherited
    return preload_for(choice)


def describe(choice: str) -> str:
    """One line for logs: what the workers spawned under `choice` will run on."""
    want = _wanted(choice)
    if not want:
        return "system malloc"
    return f"tcmalloc ({want})" if "tcmalloc" in want else f"inherited LD_PRELOAD={want}"


@contextlib.contextmanager
def spawning_with(choice: str):
    """Processes spawned inside this block (multiprocessing "spawn") preload `choice`'s malloc.

    Only ``LD_PRELOAD`` of this process's environment changes, and only for the block.
    """
    before = os.environ.get("LD_PRELOAD")
    want = _wanted(choice)
    if want:
        os.environ["LD_PRELOAD"] = want
    else:
        os.environ.pop("LD_PRELOAD", None)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("LD_PRELOAD", None)
        else:
            os.environ["LD_PRELOAD"] = before


def reexec_with(choice: str) -> None:
    """Restarts this script's process (same command line) on `choice`'s malloc, for benchmarks
    whose own process must run on the same allocator as its workers. Returns when already so
    (after the restart, LD_PRELOAD is what `choice` wants)."""
    want = _wanted(choice) or ""
    if os.environ.get("LD_PRELOAD", "") == want:
        return
    env = dict(os.environ)
    if want:
        env["LD_PRELOAD"] = want
    else:
        env.pop("LD_PRELOAD", None)
    sys.stdout.flush()
    os.execve(sys.executable, list(sys.orig_argv), env)
