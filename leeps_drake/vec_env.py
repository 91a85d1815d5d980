"""Rollout workers: the batched env in this process, or split over worker processes.

`make_vec_env(config, num_workers)` returns an object with the BatchedEnv interface
(training/interface.py). With num_workers > 1 each worker process builds its own LeepsEnv from
the (picklable) config, since Drake Diagrams cannot be pickled, and the main process steps all
workers in lockstep: actions, observations, rewards and dones travel through shared memory,
only a one-byte command and the per-episode info dicts through a pipe. A Ray or cluster backend
implements the same five methods (reset, step, curriculum_state, load_curriculum_state, close).
"""
from __future__ import annotations

import dataclasses
import multiprocessing as mp
from multiprocessing import shared_memory

import numpy as np

from leeps_drake.config import validate as validate_config
from leeps_drake.env import EnvConfig, LeepsEnv
from leeps_drake.episode_info import merge_episode_infos, merge_logs
from leeps_drake.symmetry import mirror_spec
from leeps_drake.malloc import preload_for, spawning_with
from leeps_drake.systems.pd_controller import effective_action_range
from leeps_drake.terrain.curriculum import check_kind_coverage, repartition


def split_envs(num_envs: int, num_workers: int) -> list[np.ndarray]:
    return [a for a in np.array_split(np.arange(num_envs), num_workers) if len(a)]


def check_covered(config: EnvConfig, parts) -> None:
    """A ValueError if a curriculum kind gets no env when each part (worker) of `parts` (env id
    arrays) deals its own envs over the kinds."""
    c = config.curriculum
    check_kind_coverage(c.kinds, [len(p) for p in parts], c.weights())


def leeps_env_factory(config: EnvConfig, num_envs: int, env_ids) -> LeepsEnv:
    """Picklable env factory for worker processes: `partial(leeps_env_factory, config)`."""
    return LeepsEnv(dataclasses.replace(config, num_envs=num_envs), env_ids=env_ids)


def make_vec_env(config: EnvConfig, num_workers: int = 1, malloc: str = "auto"):
    """SerialVecEnv for one worker, else ProcessVecEnv (workers on `malloc`: leeps_drake.malloc)."""
    if num_workers <= 1:
        return SerialVecEnv(config)
    return ProcessVecEnv(config, num_workers, malloc=malloc)


class SerialVecEnv(LeepsEnv):
    """All envs in this process."""

    def __init__(self, config: EnvConfig, env_ids=None):
        validate_config(config)
        check_covered(config, [np.arange(config.num_envs)])
        super().__init__(config, env_ids)

    def curriculum_state(self) -> list[dict]:
        return [self.curriculum.state_dict()]

    def load_curriculum_state(self, states: list[dict]) -> None:
        """A run saved on other workers keeps its levels (terrain.curriculum.repartition)."""
        if len(states) != 1:
            states = repartition(states, self.curriculum_state())
        self.curriculum.load_state_dict(states[0])

    def state_dict(self) -> dict:
        """The exact state (LeepsEnv.state_dict) as one part, as a worker pool gives one per
        worker."""
        return {"parts": [super().state_dict()]}

    def load_state_dict(self, state: dict) -> None:
        check_parts(state, 1)
        super().load_state_dict(state["parts"][0])

    def timing_totals(self) -> dict[str, float]:
        return dict(self.timing)

    def close(self) -> None:
        pass


def check_parts(state: dict, workers: int, chunked: bool = False) -> None:
    """A ValueError unless `state` holds one env state per worker, of this kind of worker (a
    chunked rollout worker's part holds its env's state and its action noise)."""
    parts = state.get("parts", ())
    name = {True: "chunked", False: "lockstep or serial"}
    kinds = {name[isinstance(p, dict) and "torch_rng" in p] for p in parts}
    if len(parts) != workers or kinds - {name[chunked]}:
        saved = " ".join(sorted(kinds) + ["worker"]) if kinds else "no"
        raise ValueError(f"the saved env state is of {len(parts)} {saved} process(es); this "
                         f"run has {workers} {name[chunked]} worker process(es)")


class SharedArrays:
    """Named numpy arrays in one SharedMemory block (created, or attached by name)."""

    def __init__(self, specs: dict[str, tuple[tuple, np.dtype]], name: str | None = None):
        sizes = {k: int(np.prod(s)) * np.dtype(d).itemsize for k, (s, d) in specs.items()}
        total = sum(sizes.values())
        self.shm = (shared_memory.SharedMemory(create=True, size=max(total, 1)) if name is None
                    else shared_memory.SharedMemory(name=name))
        self.arrays, off = {}, 0
        for k, (shape, dtype) in specs.items():
            self.arrays[k] = np.ndarray(shape, dtype=dtype, buffer=self.shm.buf, offset=off)
            off += sizes[k]


def _buffer_specs(n: int, obs_sizes: dict[str, int]) -> dict:
    specs = {f"obs/{k}": ((n, s), np.float32) for k, s in obs_sizes.items()}
    specs.update({"actions": ((n, 12), np.float64), "rewards": ((n,), np.float32),
                  "dones": ((n,), np.bool_), "time_outs": ((n,), np.bool_)})
    return specs


def serve_common(cmd: str, payload, env, conn) -> None:
    """Answers the commands every worker kind understands (curriculum state, the env's exact
    state, timing); each kind loads an exact state itself ("load_state")."""
    if cmd == "curriculum":
        conn.send(env.curriculum.state_dict())
    elif cmd == "load_curriculum":
        try:
            env.curriculum.load_state_dict(payload)
            conn.send(None)
        except ValueError as e:  # the learner decides; the worker stays up
            conn.send(str(e))
    elif cmd == "state":
        conn.send(env.state_dict())
    elif cmd == "timing":
        conn.send(dict(getattr(env, "timing", {}),
                       solver_failures=getattr(env, "solver_failures", 0)))
    else:
        raise ValueError(f"unknown worker command {cmd!r}")


def _worker(conn, config: EnvConfig, env_ids, shm_name: str, obs_sizes, lo: int, hi: int):
    env = LeepsEnv(config, env_ids=env_ids)
    shared = SharedArrays(_buffer_specs(obs_sizes["__n__"], {k: v for k, v in obs_sizes.items()
                                                          if k != "__n__"}), name=shm_name)
    a = shared.arrays

    def publish(obs):
        for k, v in obs.items():
            a[f"obs/{k}"][lo:hi] = v

    try:
        while True:
            cmd, payload = conn.recv()
            if cmd == "step":
                obs, rew, done, info = env.step(a["actions"][lo:hi])
                publish(obs)
                a["rewards"][lo:hi] = rew
                a["dones"][lo:hi] = done
                a["time_outs"][lo:hi] = info["time_outs"]
                conn.send((info["episode"], int(np.sum(done)), info.get("log", {})))
            elif cmd == "reset":
                publish(env.reset())
                conn.send(None)
            elif cmd == "load_state":
                try:
                    env.load_state_dict(payload)
                except ValueError as e:  # the learner decides; the worker stays up
                    conn.send(str(e))
                    continue
                publish(env.obs)
                conn.send(None)
            elif cmd == "close":
                break
            else:
                serve_common(cmd, payload, env, conn)
    finally:
        del a, shared
        conn.close()


class WorkerPool:
    """Pipes to worker processes that answer (command, payload) messages; the commands every
    worker kind understands: "curriculum", "load_curriculum", "state", "load_state", "close"."""

    _conns: list
    _procs: list
    chunked = False  # workers that run the policy themselves (training/rollout_workers.py)

    def _broadcast(self, cmd, payload=None):
        self._send_each([(cmd, payload)] * len(self._conns))
        return self._replies()

    def _send_each(self, messages) -> None:
        """messages[k] to worker k; a worker that died is a RuntimeError saying which."""
        for k, (c, m) in enumerate(zip(self._conns, messages)):
            try:
                c.send(m)
            except (BrokenPipeError, ConnectionResetError):
                self._died(k)

    def _died(self, k: int):
        self._procs[k].join(timeout=5)
        code = self._procs[k].exitcode
        raise RuntimeError(f"env worker process {k} exited ("
                           f"{'still closing' if code is None else f'exit code {code}'}; its "
                           f"error is above)") from None

    def _replies(self) -> list:
        """One reply per worker; a worker that died (its traceback is on stderr above) is a
        RuntimeError that says which, not a bare EOFError."""
        out = []
        for k, c in enumerate(self._conns):
            try:
                out.append(c.recv())
            except (EOFError, ConnectionResetError):
                self._died(k)
        return out

    def curriculum_state(self) -> list[dict]:
        return self._broadcast("curriculum")

    def load_curriculum_state(self, states: list[dict]) -> None:
        """One state per worker; a run saved on another number of workers keeps its levels,
        dealt over these workers by kind (terrain.curriculum.repartition)."""
        if len(states) != len(self._conns):
            states = repartition(states, self.curriculum_state())
        self._send_each([("load_curriculum", s) for s in states])
        errors = [e for e in self._replies() if e is not None]
        if errors:
            raise ValueError(errors[0])

    def state_dict(self) -> dict:
        """Every worker's exact env state (LeepsEnv.state_dict; a chunked worker adds its own)."""
        return {"parts": self._broadcast("state")}

    def load_state_dict(self, state: dict) -> None:
        """One part per worker, each checked by its worker; a ValueError if any does not fit."""
        check_parts(state, len(self._conns), chunked=self.chunked)
        self._send_each([("load_state", s) for s in state["parts"]])
        errors = [e for e in self._replies() if e is not None]
        if errors:
            raise ValueError(errors[0])

    def _stop_workers(self) -> None:
        for c in self._conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=5)


class ProcessVecEnv(WorkerPool):
    """num_workers processes, each stepping its share of the envs; lockstep over shared memory."""

    num_actions = 12

    @property
    def mirror(self) -> dict:
        """As LeepsEnv.mirror."""
        return mirror_spec(self._probe)

    def __init__(self, config: EnvConfig, num_workers: int, malloc: str = "auto"):
        validate_config(config)  # here, not first inside a worker
        preload_for(malloc)  # a bad name or a missing tcmalloc fails before any allocation
        self.num_envs = config.num_envs
        self.parts = split_envs(config.num_envs, num_workers)
        check_covered(config, self.parts)
        probe = dataclasses.replace(config, num_envs=1)
        self.obs_sizes = LeepsEnv.observation_sizes(probe)
        self.action_bounds = effective_action_range(config.scene.pd)
        self._probe = probe
        self._shared = SharedArrays(_buffer_specs(self.num_envs, self.obs_sizes))
        a = self._shared.arrays
        self.obs = {k: a[f"obs/{k}"] for k in self.obs_sizes}
        ctx = mp.get_context("spawn")  # fork after torch/Drake initialization is unsafe
        self._conns, self._procs = [], []
        sizes = dict(self.obs_sizes, __n__=self.num_envs)
        for ids in self.parts:
            parent, child = ctx.Pipe()
            cfg = dataclasses.replace(config, num_envs=len(ids))
            p = ctx.Process(target=_worker, args=(child, cfg, ids, self._shared.shm.name, sizes,
                                                  int(ids[0]), int(ids[-1]) + 1), daemon=True)
            with spawning_with(malloc):
                p.start()
            self._conns.append(parent)
            self._procs.append(p)

    def reset(self):
        self._broadcast("reset")
        return self.obs

    def step(self, actions):
        a = self._shared.arrays
        a["actions"][:] = actions
        replies = self._broadcast("step")
        infos = {"time_outs": a["time_outs"].copy(),
                 "episode": merge_episode_infos([(ep, k) for ep, k, _ in replies]),
                 "log": merge_logs([log for _, _, log in replies])}
        return self.obs, a["rewards"].copy(), a["dones"].copy(), infos

    def timing_totals(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for t in self._broadcast("timing"):
            for k, v in t.items():
                out[k] = out.get(k, 0.0) + v
        return out

    def close(self) -> None:
        self._stop_workers()
        self._shared.shm.close()
        self._shared.shm.unlink()

    def __del__(self):
        if getattr(self, "_procs", None) and any(p.is_alive() for p in self._procs):
            self.close()
