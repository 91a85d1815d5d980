"""OnPolicyRunner: collects rollouts from a BatchedEnv, runs PPO, logs and checkpoints.

One iteration = `ppo.num_steps_per_env` steps of every env under torch.inference_mode (numpy to
the env, preallocated buffers from it), then one PPO update. Each iteration appends a row to
<run_dir>/progress.csv and prints one line; last.pt is written every `save_every` iterations and
at the end of `learn`, best.pt whenever the mean episode reward (over the last `reward_window`
episodes) reaches a new best.

Resuming restores networks, optimizers (and the adapted learning rate), normalizer, iteration,
RNG states and, when the env has state_dict/load_state_dict, the env and the runner's episode
bookkeeping: N iterations straight then equal N/2, resume, N/2 (bitwise, single-threaded torch;
LeepsEnv, serial or over chunked or lockstep workers, as the toy env). A state that does not fit
(another num_envs, another split over workers) restarts the episodes, and resume says so.
"""
from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from training.checkpoint import (dataclass_from_dict, load_checkpoint, rng_state,
                                 save_checkpoint, seed_everything, set_rng_state)
from training.episode_book import EpisodeBook
from training.interface import BatchedEnv
from training.logger import ProgressLogger
from training.normalizer import ObservationNormalizer
from training.ppo import PPO, env_mirror
from training.storage import RolloutStorage, bootstrap_time_outs
from training.teacher import build_teacher, required_groups
from training.threads import UpdateThreads, cpu_idle_seconds
from training.train_config import RunnerConfig, TeacherTrainConfig  # noqa: F401 (re-export)


class OnPolicyRunner:
    """Teacher PPO training loop on a `BatchedEnv`.

    `config_text` (e.g. the resolved YAML) is stored in checkpoints next to the dataclass dict;
    `extra_state()` is called at each save and its dict stored as "extra" (curriculum levels);
    `resume` returns it.
    """

    def __init__(self, env: BatchedEnv, cfg: TeacherTrainConfig, run_dir: str | Path, *,
                 config_text: str | None = None,
                 extra_state: Callable[[], dict] | None = None):
        self.env, self.cfg, self.run_dir = env, cfg, Path(run_dir)
        self.config_text, self.extra_state = config_text, extra_state
        if cfg.runner.torch_threads > 0:
            torch.set_num_threads(cfg.runner.torch_threads)
        self._threads = torch.get_num_threads()
        self._update_threads = (UpdateThreads(cfg.runner.update_threads)
                                if cfg.runner.update_threads else None)
        seed_everything(cfg.runner.seed)
        self.actor_critic, self.estimator, self.adaptation = build_teacher(
            env.obs_sizes, env.num_actions, cfg.policy, cfg.estimator, cfg.adaptation,
            cfg.ppo.roa.enabled)
        self.ppo = PPO(self.actor_critic, cfg.ppo, estimator=self.estimator,
                       adaptation=self.adaptation,
                       action_bounds=getattr(env, "action_bounds", None),
                       mirror=env_mirror(env, cfg.ppo), obs_sizes=env.obs_sizes)
        self.groups = required_groups(self.actor_critic, self.estimator, self.adaptation)
        sizes = {g: env.obs_sizes[g] for g in self.groups}
        self.normalizer = (ObservationNormalizer(sizes, clip=cfg.runner.normalizer_clip)
                           if cfg.runner.normalize_observations else None)
        n = env.num_envs
        self.storage = RolloutStorage(n, cfg.ppo.num_steps_per_env, sizes, env.num_actions,
                                      self.ppo.override_sizes())
        # The current normalized observation; the torch views share the numpy memory.
        self._obs_np = {g: np.zeros((n, s), dtype=np.float32) for g, s in sizes.items()}
        self._obs = {g: torch.from_numpy(a) for g, a in self._obs_np.items()}
        self.episodes = EpisodeBook(n, cfg.runner.reward_window)
        self.iteration = 0  # completed iterations
        self.total_samples = 0
        self.wall_time = 0.0  # [s] over all learn() calls, across resumes
        self.best_reward = -float("inf")
        self._env_started = False
        self.env_restored = False  # resume loaded the env's exact state
        self._logger: ProgressLogger | None = None
        self._resumed_at: int | None = None  # iteration of the checkpoint resumed from

    @classmethod
    def from_checkpoint(cls, env: BatchedEnv, path: str | Path, run_dir: str | Path, *,
                        extra_state: Callable[[], dict] | None = None
                        ) -> tuple[OnPolicyRunner, dict]:
        """A runner built from the config embedded in `path` and resumed from it; also returns
        the checkpoint's "extra" dict."""
        payload = load_checkpoint(path, "teacher")
        cfg = dataclass_from_dict(TeacherTrainConfig, payload["config"])
        runner = cls(env, cfg, run_dir, config_text=payload["config_text"],
                     extra_state=extra_state)
        return runner, runner.resume(path)

    # ---------------------------------------------------------------------------- rollouts
    def _ingest(self, obs: dict[str, np.ndarray]) -> None:
        """Take a new env observation into the normalized buffers (updating the statistics)."""
        needed = {g: obs[g] for g in self.groups}
        if self.normalizer is None:
            for g, x in needed.items():
                np.copyto(self._obs_np[g], x)
            return
        self.normalizer.update(needed)
        self.normalizer.normalize(needed, out=self._obs_np)

    def _collect(self, sums: dict[str, float], counts: dict[str, float]) -> float:
        """One rollout into the storage; returns the sum of rewards. Fills per-term sums."""
        self.ppo.set_normalization(self.normalizer)  # the rollout's, for the mirror loss
        if hasattr(self.env, "collect"):
            return self._collect_chunk(sums, counts)
        gamma = self.cfg.ppo.gamma
        reward_sum = 0.0
        self.storage.clear()
        with torch.inference_mode():
            for _ in range(self.cfg.ppo.num_steps_per_env):
                actions, log_prob, mean, std, values, overrides = self.ppo.act(self._obs,
                                                                               self.iteration)
                obs, rewards, dones, infos = self.env.step(actions.numpy())
                time_outs = infos.get("time_outs")
                time_outs = (torch.from_numpy(np.asarray(time_outs)) if time_outs is not None
                             else torch.zeros(self.env.num_envs, dtype=torch.bool))
                r = bootstrap_time_outs(torch.from_numpy(rewards), values, time_outs, gamma)
                self.storage.add(self._obs, actions, log_prob, values, mean, std, r,
                                 torch.from_numpy(dones), overrides)
                self._ingest(obs)
                reward_sum += float(rewards.sum())
                self._track_episodes(rewards, dones, infos, sums, counts)
            last_values = self.actor_critic.value(self._obs)
        self.storage.compute_returns(last_values.clone(), gamma, self.cfg.ppo.lam)
        return reward_sum

    def _collect_chunk(self, sums: dict[str, float], counts: dict[str, float]) -> float:
        """One rollout from workers that act themselves (training/rollout_workers.py).

        They act on observations normalized with the statistics frozen at the start of the
        iteration; the statistics then take in the chunk's raw observations."""
        env = self.env
        weights = {"actor_critic": self.actor_critic.state_dict()}
        if self.estimator is not None:
            weights["estimator"] = self.estimator.state_dict()
        if self.adaptation is not None:
            weights["adaptation"] = self.adaptation.state_dict()
        norm = self.normalizer.state_dict() if self.normalizer is not None else None
        steps, overrides = env.collect(weights, norm, self.iteration)
        self._env_started = True  # the workers reset their envs at their first collect
        chunk = {k: torch.from_numpy(env.chunk(k)) for k in (
            "actions", "log_probs", "values", "means", "stds", "rewards", "dones")}
        obs = {g: torch.from_numpy(env.chunk(f"obs/{g}")) for g in self.groups}
        ovr = {k: torch.from_numpy(env.chunk(f"ovr/{k}")) for k in overrides}
        raw_rewards = env.chunk("raw_rewards")
        dones = chunk["dones"].numpy()
        self.storage.clear()
        for t in range(self.cfg.ppo.num_steps_per_env):
            self.storage.add({g: x[t] for g, x in obs.items()}, chunk["actions"][t],
                             chunk["log_probs"][t], chunk["values"][t], chunk["means"][t],
                             chunk["stds"][t], chunk["rewards"][t], chunk["dones"][t],
                             {k: x[t] for k, x in ovr.items()})
            self._track_episodes(raw_rewards[t], dones[t], steps[t], sums, counts)
        if self.normalizer is not None:
            self.normalizer.update({g: env.chunk(f"raw/{g}").reshape(-1, self.env.obs_sizes[g])
                                    for g in self.groups})
        last_values = torch.from_numpy(env.chunk("last_values"))
        self.storage.compute_returns(last_values, self.cfg.ppo.gamma, self.cfg.ppo.lam)
        return float(raw_rewards.sum())

    def _track_episodes(self, rewards, dones, infos, sums, counts) -> None:
        self.episodes.track(rewards, dones, infos, sums, counts)

    # ------------------------------------------------------------------------------ training
    stop_requested = False

    def request_stop(self) -> None:
        """Ends learn() after the iteration in progress (a signal handler may call it)."""
        self.stop_requested = True

    def learn(self, num_iterations: int) -> None:
        if self._logger is None:
            self._logger = ProgressLogger(self.run_dir, tensorboard=self.cfg.runner.tensorboard,
                                          resume_iteration=self._resumed_at)
        if not self._env_started and not hasattr(self.env, "collect"):
            self._ingest(self.env.reset())
            self._env_started = True
        steps = self.cfg.ppo.num_steps_per_env * self.env.num_envs
        ran = 0
        for _ in range(num_iterations):
            if self.stop_requested:
                break
            ran += 1
            start = time.perf_counter()
            sums, counts = {}, {}
            reward_sum = self._collect(sums, counts)
            threads = self._threads
            if self._update_threads is not None:
                threads = self._update_threads.next()
                torch.set_num_threads(threads)
            timed = self._update_threads is not None
            idle_before = cpu_idle_seconds() if timed else None
            collected = time.perf_counter()
            try:
                losses = self.ppo.update(self.storage, self.iteration)
            finally:
                torch.set_num_threads(self._threads)
            done = time.perf_counter()
            if timed:
                idle_after = cpu_idle_seconds()
                self._update_threads.record(
                    threads, done - collected, None if idle_before is None or idle_after is None
                    else idle_after - idle_before)
            losses["update_threads"] = threads
            self.total_samples += steps
            self.wall_time += done - start
            self._log(losses, sums, counts, reward_sum / steps, collected - start,
                      done - collected)
            self.iteration += 1
            mean_reward = self.episodes.mean_reward()
            if mean_reward > self.best_reward:  # (False while NaN: no episode has ended)
                self.best_reward = mean_reward
                self.save(self.run_dir / "best.pt")
            if self.iteration % self.cfg.runner.save_every == 0:
                self.save(self.run_dir / "last.pt")
        if ran > 0 and self.iteration % self.cfg.runner.save_every != 0:
            self.save(self.run_dir / "last.pt")  # the final state, unless just written

    def _log(self, losses, sums, counts, step_reward, collect_s, update_s) -> None:
        samples_per_s = self.cfg.ppo.num_steps_per_env * self.env.num_envs / (collect_s + update_s)
        mean_reward = self.episodes.mean_reward()
        mean_length = self.episodes.mean_length()
        row = {"iteration": self.iteration, "samples": self.total_samples,
               "wall_time": self.wall_time, "collection_time": collect_s,
               "update_time": update_s, "samples_per_s": samples_per_s,
               "clock": time.time(),  # [s] Unix time: end-to-end wall incl. what learn() omits
               "mean_reward": mean_reward, "mean_episode_length": mean_length,
               "mean_step_reward": step_reward}
        row.update({k: sums[k] / counts[k] for k in sums})
        busy = getattr(self.env, "busy_seconds", None)  # workers that time their own chunks
        if busy:
            row["worker_busy_max"], row["worker_busy_min"] = max(busy), min(busy)
        plain = ("learning_rate", "kl", "action_std", "roa_coef", "update_threads")
        row.update({(k if k in plain else f"Loss/{k}"): v for k, v in losses.items()})
        self._logger.log(row)
        if self.cfg.runner.print_progress:
            print(f"it {self.iteration:6d} | {samples_per_s:8.0f} samples/s | mean reward "
                  f"{mean_reward:9.3f} | ep len {mean_length:6.1f} | lr "
                  f"{losses['learning_rate']:.1e}", flush=True)

    # --------------------------------------------------------------------------- checkpoints
    def checkpoint_payload(self) -> dict[str, Any]:
        model = {"actor_critic": self.actor_critic.state_dict()}
        if self.estimator is not None:
            model["estimator"] = self.estimator.state_dict()
        if self.adaptation is not None:
            model["adaptation"] = self.adaptation.state_dict()
        runner_state = {
            **self.episodes.state_dict(),
            "total_samples": self.total_samples, "wall_time": self.wall_time,
            "best_reward": self.best_reward}
        if callable(getattr(self.env, "state_dict", None)) and self._env_started:
            runner_state["env_state"] = self.env.state_dict()
            if not hasattr(self.env, "collect"):  # chunked workers keep their own
                runner_state["obs"] = {g: a.copy() for g, a in self._obs_np.items()}
        return {"kind": "teacher", "model": model, "optimizer": self.ppo.state_dict(),
                "normalizer": self.normalizer.state_dict() if self.normalizer else None,
                "iteration": self.iteration, "rng": rng_state(),
                "config": dataclasses.asdict(self.cfg), "config_text": self.config_text,
                "obs_sizes": dict(self.env.obs_sizes), "num_actions": self.env.num_actions,
                "extra": self.extra_state() if self.extra_state else {},
                "runner_state": runner_state}

    def save(self, path: str | Path) -> Path:
        return save_checkpoint(path, self.checkpoint_payload())

    def resume(self, path: str | Path) -> dict:
        """Continue from a teacher checkpoint; returns its "extra" dict for the caller."""
        payload = load_checkpoint(path, "teacher")
        if payload["obs_sizes"] != dict(self.env.obs_sizes) or \
                payload["num_actions"] != self.env.num_actions:
            raise ValueError(f"{path} was trained on obs_sizes {payload['obs_sizes']}, "
                             f"{payload['num_actions']} actions; this env has "
                             f"{dict(self.env.obs_sizes)}, {self.env.num_actions}")
        state = payload["runner_state"]
        # Another num_envs (a config change at resume): episodes restart, counters carry on.
        same_envs = len(state["ep_return"]) == self.env.num_envs
        model = payload["model"]
        try:
            self.actor_critic.load_state_dict(model["actor_critic"])
            if self.estimator is not None:
                self.estimator.load_state_dict(model["estimator"])
            if self.adaptation is not None:
                self.adaptation.load_state_dict(model["adaptation"])
        except (RuntimeError, KeyError) as e:  # torch lists every mismatched tensor
            raise ValueError(f"{path} holds networks that do not fit this config's (another "
                             f"shape, or a module it lacks: "
                             f"{str(e).splitlines()[-1].strip() or type(e).__name__})") from None
        self.ppo.load_state_dict(payload["optimizer"])
        if self.normalizer is not None:
            self.normalizer.load_state_dict(payload["normalizer"])
        self.iteration = int(payload["iteration"])
        self.episodes.load_state_dict(state, episodes=same_envs)
        self.total_samples = int(state["total_samples"])
        self.wall_time = float(state["wall_time"])
        self.best_reward = float(state["best_reward"])
        self.env_restored = False
        if "env_state" in state and callable(getattr(self.env, "load_state_dict", None)):
            why = (f"it holds {len(state['ep_return'])} envs, this run {self.env.num_envs}"
                   if not same_envs else None)
            if why is None:
                try:
                    self.env.load_state_dict(state["env_state"])
                    self.env_restored = True
                except ValueError as e:  # another split over workers, another layout
                    why = str(e)
            if why:
                print(f"resume: the episodes in {path} restart ({why})", flush=True)
        if self.env_restored:
            for g, a in state.get("obs", {}).items():
                np.copyto(self._obs_np[g], a)
            self._env_started = True
        else:  # the env restarts: reset on the next learn()
            self._env_started = False
            self.episodes.restart_episodes()
        set_rng_state(payload["rng"])
        self._resumed_at = self.iteration
        if self._logger is not None:
            self._logger.close()
        self._logger = None  # reopened by learn(), dropping rows past the checkpoint
        return payload["extra"]
