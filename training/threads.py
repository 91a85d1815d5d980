"""The learner's torch thread count for the PPO update, picked by timing it.

On this 2-core machine the update is compute-bound and the rollout workers wait while it runs, so
2 threads do it faster than 1 -- but only while the other core is free. The teacher's update
(GOMP_SPINCOUNT=30000): standalone on synthetic rollouts 0.27 s on 2 threads against 0.39 s on 1,
in the run 0.18-0.23 s against 0.27-0.30 s. Beside one busy process the standalone update took
2.4 s on 2 threads and 0.40 s on 1 (every parallel op waits for the descheduled thread); probes
in the run that met a busy neighbour took up to 7.8 s. Which is faster therefore changes with whatever else runs on the machine, and
`UpdateThreads` follows it by timing:

- every choice is tried once, then the fastest is kept;
- when the kept choice's update is slower than `slack` x another's last time `patience` times in
  a row, that one is taken (a busy neighbour appeared; one slow update alone is noise: a
  2-thread update that a short command beside it slowed once would otherwise cost the
  faster choice until the next probe);
- every `probe_every` updates the fastest other choice is tried once; a probe that loses
  doubles the interval (up to `max_probe_every`), one that wins resets it;
- an update that left at least `idle_cores` cores idle (`record(..., idle=...)`, from
  `cpu_idle_seconds` around it) while a larger choice exists brings the next probe forward, at
  most once per `probe_every` updates: a busy neighbour that has gone would otherwise keep the
  run on 1 thread until the backed-off probe (runs/teacher2 iterations 62700-62930 of
  2026-12-18: 230 updates on 1 thread at 0.62 s, a quarter of the CPU idle, after evaluations
  beside the run had made the 2-thread probes lose).

The thread count changes the order of float reductions in torch's kernels, so a run that uses
more than one choice is not bit-reproducible (resume exactly needs a single choice).
"""
from __future__ import annotations

import os


def cpu_idle_seconds() -> float | None:
    """Idle CPU time of the whole machine so far [s, summed over cores], from /proc/stat's
    idle and iowait; None where there is no /proc/stat."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
        return (int(fields[4]) + int(fields[5])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


class UpdateThreads:
    """`next()` -> the thread count for this update; `record(threads, seconds)` after it."""

    def __init__(self, choices, *, probe_every: int = 50, max_probe_every: int = 400,
                 slack: float = 1.25, patience: int = 2, idle_cores: float = 0.5):
        choices = [int(c) for c in choices]
        if not choices or min(choices) < 1 or len(set(choices)) != len(choices):
            raise ValueError(f"update thread choices must be distinct positive counts, got "
                             f"{choices}")
        if not 1 <= probe_every <= max_probe_every or slack < 1.0 or patience < 1 \
                or not idle_cores >= 0:
            raise ValueError(f"UpdateThreads needs 1 <= probe_every <= max_probe_every, "
                             f"slack >= 1, patience >= 1 and idle_cores >= 0; got "
                             f"{probe_every}, {max_probe_every}, {slack}, {patience}, "
                             f"{idle_cores}")
        self.choices = choices
        self.current = choices[0]
        self.last: dict[int, float] = {}  # threads -> seconds of its latest update
        self.base_interval = self.interval = int(probe_every)
        self.max_interval = int(max_probe_every)
        self.slack = float(slack)
        self.patience = int(patience)
        self.idle_cores = float(idle_cores)
        self.slow = 0  # consecutive updates of the kept choice over slack x another's time
        self.since_probe = 0

    def _others(self) -> list[int]:
        return [c for c in self.choices if c != self.current]

    def next(self) -> int:
        untried = [c for c in self.choices if c not in self.last]
        if untried:
            return untried[0]
        if self.since_probe >= self.interval and self._others():
            return min(self._others(), key=self.last.__getitem__)
        return self.current

    def record(self, threads: int, seconds: float, idle: float | None = None) -> None:
        """threads: the update's count; seconds: its wall time; idle: the machine's idle
        CPU-seconds during it (cpu_idle_seconds after minus before), if known."""
        first_round = len(self.last) < len(self.choices)
        self.last[threads] = float(seconds)
        if len(self.last) < len(self.choices):  # still trying each once
            return
        if first_round:  # every choice tried once: keep the fastest
            self.current = min(self.choices, key=self.last.__getitem__)
            self.since_probe = 0
            return
        if threads != self.current:  # a probe
            if seconds < self.last[self.current]:
                self.current, self.slow = threads, 0
                self.interval = self.base_interval
            else:  # a probe that lost
                self.interval = min(2 * self.interval, self.max_interval)
            self.since_probe = 0
            return
        self.since_probe += 1
        others = self._others()
        if others:
            best = min(others, key=self.last.__getitem__)
            self.slow = self.slow + 1 if seconds > self.slack * self.last[best] else 0
            if self.slow >= self.patience:  # the kept choice got slow
                self.current, self.slow = best, 0
                self.since_probe = 0
                return
        if (idle is not None and seconds > 0 and idle / seconds >= self.idle_cores
                and any(c > threads for c in self.choices)
                and self.since_probe >= self.base_interval):  # a free core: probe now
            self.interval = self.base_interval
