"""Rollout workers that run the policy themselves and return whole rollout chunks.

Each worker process builds its own env from a picklable factory (Drake Diagrams cannot be
pickled) and a copy of the teacher's networks. Once per iteration the learner sends the network
weights and the frozen normalizer statistics; every worker then steps its envs for
`num_steps_per_env` steps with no per-step round trip to the learner and leaves the chunk in
shared memory: normalized observations, actions, log-probs, values, Gaussian means/stds, the
actor-input overrides, rewards (time-out bootstrap included), dones, the raw observations (for
the normalizer statistics) and the values of the last observation. The learner copies the chunk
into its RolloutStorage and runs PPO while the workers wait. A Ray or cluster backend implements
the same `collect` / `curriculum_state` / `load_curriculum_state` / `state_dict` /
`load_state_dict` / `close` methods.
"""
import multiprocessing as mp
import time

import numpy as np
import torch

from leeps_drake.episode_info import merge_episode_infos, merge_logs
from leeps_drake.malloc import preload_for, spawning_with
from leeps_drake.vec_env import SharedArrays, WorkerPool, serve_common, split_envs


def _chunk_specs(T: int, n: int, obs_sizes, override_sizes, A: int) -> dict:
    s = {}
    for g, k in obs_sizes.items():
        s[f"obs/{g}"] = ((T, n, k), np.float32)
        s[f"raw/{g}"] = ((T, n, k), np.float32)
    for g, k in override_sizes.items():
        s[f"ovr/{g}"] = ((T, n, k), np.float32)
    s.update({"actions": ((T, n, A), np.float32), "log_probs": ((T, n), np.float32),
              "values": ((T, n), np.float32), "means": ((T, n, A), np.float32),
              "stds": ((T, n, A), np.float32), "rewards": ((T, n), np.float32),
              "raw_rewards": ((T, n), np.float32), "dones": ((T, n), np.bool_),
              "last_values": ((n,), np.float32)})
    return s


def _as_arrays(weights: dict) -> dict:
    """Each module's state dict as numpy arrays, which pickle inline. A torch tensor sent
    through a Pipe goes as a shared file descriptor, one connection and handshake per tensor
    (45 here): 15.6 ms per worker per iteration against 3.2 ms for the arrays
    (benchmarks/results/weights_pipe.txt)."""
    return {m: {k: v.numpy() for k, v in sd.items()} for m, sd in weights.items()}


def _worker_main(conn, env_factory, env_args, teacher_cfg, shm_name, specs_args):
    torch.set_num_threads(1)
    # The action noise: one stream per worker (by its first env id), set by the run's seed.
    torch.manual_seed(teacher_cfg.runner.seed * 100_003 + int(env_args[1][0]))
    from training.normalizer import ObservationNormalizer
    from training.ppo import PPO, env_mirror
    from training.teacher import build_teacher, required_groups
    env = env_factory(*env_args)
    cfg = teacher_cfg
    ac, est, adapt = build_teacher(env.obs_sizes, env.num_actions, cfg.policy, cfg.estimator,
                                   cfg.adaptation, cfg.ppo.roa.enabled)
    ppo = PPO(ac, cfg.ppo, estimator=est, adaptation=adapt,
              action_bounds=getattr(env, "action_bounds", None),
              mirror=env_mirror(env, cfg.ppo), obs_sizes=env.obs_sizes)
    groups = required_groups(ac, est, adapt)
    sizes = {g: env.obs_sizes[g] for g in groups}
    normalizer = ObservationNormalizer(sizes, clip=cfg.runner.normalizer_clip)
    block = SharedArrays(_chunk_specs(*specs_args), name=shm_name)
    a = block.arrays
    n = env.num_envs
    obs_np = {g: np.zeros((n, s), np.float32) for g, s in sizes.items()}
    obs_t = {g: torch.from_numpy(x) for g, x in obs_np.items()}
    # The envs are reset at the first collect, not here: a resumed run's curriculum levels
    # arrive after the workers start (load_curriculum), and the first tiles must be theirs.
    raw = None
    gamma = cfg.ppo.gamma
    try:
        while True:
            cmd, payload = conn.recv()
            if cmd == "collect":
                started = time.perf_counter()
                weights, norm_state, iteration, T = payload
                for module, key in ((ac, "actor_critic"), (est, "estimator"),
                                    (adapt, "adaptation")):
                    if module is not None:
                        module.load_state_dict({k: torch.from_numpy(v)
                                                for k, v in weights[key].items()})
                if norm_state is not None:
                    normalizer.load_state_dict(norm_state)
                if raw is None:
                    raw = env.reset()
                infos_per_step = []
                with torch.inference_mode():
                    for t in range(T):
                        for g in groups:
                            a[f"raw/{g}"][t] = raw[g]
                        if norm_state is not None:
                            normalizer.normalize({g: raw[g] for g in groups}, out=obs_np)
                        else:
                            for g in groups:
                                np.copyto(obs_np[g], raw[g])
                        for g in groups:
                            a[f"obs/{g}"][t] = obs_np[g]
                        actions, logp, mean, std, values, ovr = ppo.act(obs_t, iteration)
                        raw, rew, done, info = env.step(actions.numpy())
                        to = np.asarray(info.get("time_outs", np.zeros(n, bool)))
                        v = values.numpy()
                        a["actions"][t] = actions.numpy()
                        a["log_probs"][t] = logp.numpy()
                        a["values"][t] = v
                        a["means"][t] = mean.numpy()
                        a["stds"][t] = std.numpy()
                        a["raw_rewards"][t] = rew
                        a["rewards"][t] = rew + gamma * v * to
                        a["dones"][t] = done
                        for k, x in ovr.items():
                            a[f"ovr/{k}"][t] = x.numpy()
                        infos_per_step.append((info.get("episode", {}), int(done.sum()),
                                               info.get("log", {})))
                    if norm_state is not None:
                        normalizer.normalize({g: raw[g] for g in groups}, out=obs_np)
                    else:
                        for g in groups:
                            np.copyto(obs_np[g], raw[g])
                    a["last_values"][:] = ac.value(obs_t).numpy()
                conn.send((infos_per_step, sorted(ovr), time.perf_counter() - started))
            elif cmd == "state":  # the env's, and this worker's action noise
                conn.send({"env": env.state_dict(), "torch_rng": torch.get_rng_state()})
            elif cmd == "load_state":
                try:
                    env.load_state_dict(payload["env"])
                except ValueError as e:  # the learner decides; the worker stays up
                    conn.send(str(e))
                    continue
                torch.set_rng_state(payload["torch_rng"])
                raw = env.obs  # (the arrays env.step returns)
                conn.send(None)
            elif cmd == "restart":  # reset at the next collect (another worker's load failed)
                raw = None
                conn.send(None)
            elif cmd == "close":
                break
            else:
                serve_common(cmd, payload, env, conn)
    finally:
        del a, block
        conn.close()


class ChunkedRolloutWorkers(WorkerPool):
    """`num_workers` processes, each holding `env_factory(num_envs_k, env_ids_k)`."""

    chunked = True

    def __init__(self, env_factory, num_envs: int, num_workers: int, teacher_cfg, obs_sizes,
                 num_actions: int, override_sizes: dict[str, int], groups, *,
                 action_bounds: np.ndarray | None = None, mirror: dict | None = None,
                 malloc: str = "auto"):
        preload_for(malloc)  # a bad name or a missing tcmalloc fails before any allocation
        self.num_envs, self.num_actions = num_envs, num_actions
        if action_bounds is not None:  # the optional BatchedEnv attribute, for PPO's bounds loss
            self.action_bounds = np.asarray(action_bounds, dtype=float)
        if mirror is not None:  # the optional BatchedEnv attribute, for PPO's mirror loss
            self.mirror = mirror
        self.obs_sizes = dict(obs_sizes)
        self.T = teacher_cfg.ppo.num_steps_per_env
        self.groups = list(groups)
        sizes = {g: self.obs_sizes[g] for g in self.groups}
        self.parts = split_envs(num_envs, num_workers)
        ctx = mp.get_context("spawn")
        self._blocks, self._conns, self._procs = [], [], []
        for ids in self.parts:
            specs_args = (self.T, len(ids), sizes, override_sizes, num_actions)
            block = SharedArrays(_chunk_specs(*specs_args))
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker_main, args=(
                child, env_factory, (len(ids), ids), teacher_cfg, block.shm.name, specs_args),
                daemon=True)
            with spawning_with(malloc):  # Drake's per-step allocations: leeps_drake.malloc
                p.start()
            self._blocks.append(block)
            self._conns.append(parent)
            self._procs.append(p)

    def collect(self, weights, normalizer_state, iteration: int):
        """Runs one chunk on every worker; returns (per-step merged infos, override names).
        Each worker's seconds from the command to its reply are left in `busy_seconds`."""
        arrays = _as_arrays(weights)
        self._send_each([("collect", (arrays, normalizer_state, iteration, self.T))]
                        * len(self._conns))
        replies = self._replies()
        self.busy_seconds = [busy for _, _, busy in replies]
        steps = []
        for t in range(self.T):
            steps.append({
                "episode": merge_episode_infos([(infos[t][0], infos[t][1])
                                                for infos, _, _ in replies]),
                "log": merge_logs([infos[t][2] for infos, _, _ in replies])})
        return steps, replies[0][1]

    def load_state_dict(self, state: dict) -> None:
        """WorkerPool.load_state_dict; if any worker refuses its part, every worker resets its
        envs at the next collect, so that no worker goes on with episodes the runner restarts."""
        try:
            super().load_state_dict(state)
        except ValueError:
            self._broadcast("restart")
            raise

    def chunk(self, key: str) -> np.ndarray:
        """One chunk array over all workers, envs concatenated on axis 1 (axis 0 if 1-D)."""
        arrays = [b.arrays[key] for b in self._blocks]
        return np.concatenate(arrays, axis=1 if arrays[0].ndim > 1 else 0)

    def close(self) -> None:
        self._stop_workers()
        for b in self._blocks:
            b.shm.close()
            b.shm.unlink()
