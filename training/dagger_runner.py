"""DaggerRunner: distils a trained teacher into the depth student on the Drake env (EP's DAgger).

One iteration = one window of `dagger.num_steps_per_window` steps of every env, driven by the
student (pure DAgger) and labelled by the teacher (training/dagger.py), then one Adam step of
BPTT over the window. Each iteration appends a row to <run_dir>/progress.csv (action loss,
gradient norm, episode returns, success and curriculum levels, as the teacher's runner logs
them) and prints one line; last.pt (a "student" checkpoint: `load_student`, `simulate --policy`)
is written every `save_every` iterations and at the end.

The run keeps its own copy of the teacher (<run_dir>/teacher.pt), so that a resume labels with
the same teacher whatever became of the file it started from. Resuming restores the student,
its optimizer, the iteration, RNG states, the env's exact state (LeepsEnv.state_dict, serial or
over lockstep workers), the raw observations and the GRU state: N iterations straight equal
N/2, resume, N/2 (tests/training/test_train_student.py). A resume on another env layout
(num_envs, workers, robots_per_world) restarts the episodes and keeps the curriculum levels.
"""
# (No `from __future__ import annotations`: pydrake's typed YAML loader reads the config
# dataclasses' field types, which must be types, not strings.)

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from leeps_drake.checks import check_number
from leeps_drake.env import EnvConfig
from leeps_drake.policies.depth_backbone import DepthBackboneConfig
from leeps_drake.policies.student import StudentPolicy
from training.checkpoint import (load_checkpoint, save_checkpoint, seed_everything,
                                 set_rng_state)
from training.dagger import DaggerConfig, DaggerTrainer, student_payload
from training.episode_book import EpisodeBook
from training.logger import ProgressLogger
from training.teacher import Teacher


@dataclass
class StudentRunConfig:
    """A DAgger run: the teacher it distils, the env (the teacher's, depth frames on, with any
    changes the run's YAML makes), the student's backbone and the DAgger settings."""

    teacher: str = ""  # the teacher checkpoint (training/train.py's last.pt, best.pt, ...)
    env: EnvConfig = field(default_factory=EnvConfig)
    depth: DepthBackboneConfig = field(default_factory=DepthBackboneConfig)
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    iterations: int = 1000  # DAgger windows (one gradient step each), counting resumed ones
    workers: int = 1  # env worker processes (lockstep over shared memory when > 1)
    malloc: str = "auto"  # the workers' malloc (leeps_drake/malloc.py)
    seed: int = 1  # seeds torch, numpy and python random before the student is built
    save_every: int = 10  # [iterations] between last.pt writes
    reward_window: int = 100  # [episodes] in the logged mean episode reward / length
    torch_threads: int = 1  # the learner's torch threads (inference and the BPTT update)
    tensorboard: bool = False  # also log to <run_dir>/tb when tensorboard is installed
    print_progress: bool = True
    plot_every: int = 100  # [iterations] between learning-curve PNG refreshes

    def validate(self):
        if not self.teacher:
            raise ValueError("teacher: the teacher checkpoint to distil is not given")
        if not self.env.depth_enabled:
            raise ValueError("env.depth_enabled: the student reads depth frames; it must be "
                             "true")
        d, b = self.env.depth, self.depth
        if (d.out_height, d.out_width) != (b.image_height, b.image_width):
            raise ValueError(f"depth.image_height x image_width {b.image_height} x "
                             f"{b.image_width} differ from the env's frames "
                             f"(env.depth.out_height x out_width {d.out_height} x "
                             f"{d.out_width})")
        for name in ("iterations", "seed", "torch_threads"):
            check_number(name, getattr(self, name), low=0, integer=True)
        for name in ("workers", "save_every", "reward_window", "plot_every"):
            check_number(name, getattr(self, name), low=1, integer=True)
        check_number("dagger.num_steps_per_window", self.dagger.num_steps_per_window, low=1,
                     integer=True)
        check_number("dagger.learning_rate", self.dagger.learning_rate, low=0.0,
                     low_open=True)
        check_number("dagger.max_grad_norm", self.dagger.max_grad_norm, low=0.0,
                     low_open=True)


def check_teacher_fits(teacher: Teacher, obs_sizes: dict[str, int]) -> None:
    """A ValueError naming the first observation group the env gives otherwise than the
    teacher was trained on (the labels would be garbage)."""
    for g, size in teacher.obs_sizes.items():
        if obs_sizes.get(g) != size:
            raise ValueError(f"the teacher reads {size} values of group {g!r}; this env gives "
                             f"{obs_sizes.get(g, 'none')} (its env config differs from the "
                             f"teacher's)")
    if teacher.num_actions != 12:
        raise ValueError(f"the teacher acts with {teacher.num_actions} actions, the A1 has 12")


class DaggerRunner:
    """The DAgger loop on a BatchedEnv with depth frames; see the module docstring."""

    def __init__(self, env, teacher: Teacher, cfg: StudentRunConfig, run_dir: str | Path, *,
                 extra_state=None):
        self.env, self.teacher, self.cfg = env, teacher, cfg
        self.run_dir = Path(run_dir)
        self.extra_state = extra_state
        check_teacher_fits(teacher, dict(env.obs_sizes))
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        seed_everything(cfg.seed)
        self.student = StudentPolicy(teacher.actor_critic, env.obs_sizes, cfg.depth,
                                     adaptation=teacher.adaptation, estimator=teacher.estimator)
        self.trainer = DaggerTrainer(self.student, cfg.dagger)
        n = env.num_envs
        self.iteration = 0
        self.total_samples = 0
        self.wall_time = 0.0
        self._obs: dict[str, np.ndarray] | None = None  # raw obs the next window starts from
        self._hidden = self.student.initial_hidden(n)
        self.episodes = EpisodeBook(n, cfg.reward_window)
        self._logger: ProgressLogger | None = None
        self._resumed_at: int | None = None
        self.stop_requested = False

    def request_stop(self) -> None:
        """Ends learn() after the window in progress (a signal handler may call it)."""
        self.stop_requested = True

    # ------------------------------------------------------------------------------ training
    def learn(self, num_iterations: int) -> None:
        if self._logger is None:
            self._logger = ProgressLogger(self.run_dir, tensorboard=self.cfg.tensorboard,
                                          resume_iteration=self._resumed_at)
        if self._obs is None:
            self._obs = {g: np.array(x) for g, x in self.env.reset().items()}
        steps = self.cfg.dagger.num_steps_per_window * self.env.num_envs
        ran = 0
        for _ in range(num_iterations):
            if self.stop_requested:
                break
            ran += 1
            start = time.perf_counter()
            sums: dict[str, float] = {}
            counts: dict[str, float] = {}

            def on_step(rewards, dones, infos):
                self.episodes.track(rewards, dones, infos, sums, counts)
            window, obs, self._hidden = self.trainer.collect(self.env, self.teacher, self._obs,
                                                             self._hidden, on_step=on_step)
            # The env's arrays are rewritten by its next step: keep this window's last obs.
            self._obs = {g: np.array(x) for g, x in obs.items()}
            collected = time.perf_counter()
            losses = self.trainer.update(window)
            done = time.perf_counter()
            self.total_samples += steps
            self.wall_time += done - start
            self._log(losses, sums, counts, collected - start, done - collected)
            self.iteration += 1
            if self.iteration % self.cfg.save_every == 0:
                self.save(self.run_dir / "last.pt")
        if ran > 0 and self.iteration % self.cfg.save_every != 0:
            self.save(self.run_dir / "last.pt")

    def _log(self, losses, sums, counts, collect_s, update_s) -> None:
        steps = self.cfg.dagger.num_steps_per_window * self.env.num_envs
        samples_per_s = steps / (collect_s + update_s)
        mean_reward = self.episodes.mean_reward()
        mean_length = self.episodes.mean_length()
        row = {"iteration": self.iteration, "samples": self.total_samples,
               "wall_time": self.wall_time, "collection_time": collect_s,
               "update_time": update_s, "samples_per_s": samples_per_s, "clock": time.time(),
               "mean_reward": mean_reward, "mean_episode_length": mean_length,
               "Loss/action": losses["action_loss"], "Loss/grad_norm": losses["grad_norm"]}
        row.update({k: sums[k] / counts[k] for k in sums})
        self._logger.log(row)
        if self.cfg.print_progress:
            success = row.get("Episode/success", float("nan"))
            print(f"it {self.iteration:6d} | {samples_per_s:6.0f} samples/s | action loss "
                  f"{losses['action_loss']:8.4f} | mean reward {mean_reward:8.3f} | ep len "
                  f"{mean_length:6.1f} | success {success:5.2f}", flush=True)

    # --------------------------------------------------------------------------- checkpoints
    def checkpoint_payload(self) -> dict[str, Any]:
        extra = self.extra_state() if self.extra_state else {}
        payload = student_payload(self.student, self.trainer, self.teacher, self.cfg.depth,
                                  dict(self.env.obs_sizes), self.iteration, extra=extra)
        runner_state = {
            **self.episodes.state_dict(),
            "total_samples": self.total_samples, "wall_time": self.wall_time}
        if self._obs is not None:
            runner_state["obs"] = {g: a.copy() for g, a in self._obs.items()}
            runner_state["hidden"] = self._hidden.numpy().copy()
            if callable(getattr(self.env, "state_dict", None)):
                runner_state["env_state"] = self.env.state_dict()
        payload["runner_state"] = runner_state
        payload["run_config"] = dataclasses.asdict(self.cfg)
        return payload

    def save(self, path: str | Path) -> Path:
        return save_checkpoint(path, self.checkpoint_payload())

    def resume(self, path: str | Path) -> dict:
        """Continue from this run's last.pt; returns its "extra" dict. A ValueError if it does
        not fit (another observation layout, another student shape). An env state that does
        not fit this env (another num_envs, split over workers or Drake worlds) restarts the
        episodes, with a line that says so; the curriculum levels then come from "extra"."""
        payload = load_checkpoint(path, "student")
        if payload["obs_sizes"] != dict(self.env.obs_sizes):
            raise ValueError(f"{path} was trained on obs_sizes {payload['obs_sizes']}; this env "
                             f"has {dict(self.env.obs_sizes)}")
        try:
            self.student.load_state_dict(payload["model"]["student"])
        except RuntimeError as e:
            raise ValueError(f"{path} holds a student that does not fit this config's "
                             f"({str(e).splitlines()[-1].strip()})") from None
        self.trainer.load_state_dict(payload["optimizer"])
        for group in self.trainer.optimizer.param_groups:  # the config's, if it changed
            group["lr"] = self.cfg.dagger.learning_rate
        self.iteration = int(payload["iteration"])
        state = payload["runner_state"]
        self.total_samples = int(state["total_samples"])
        self.wall_time = float(state["wall_time"])
        restored, why = False, None
        if "obs" in state and "env_state" not in state:
            why = f"{path} holds no env state"
        elif "obs" in state:
            if len(state["ep_return"]) != self.env.num_envs:
                why = f"it holds {len(state['ep_return'])} envs, this run {self.env.num_envs}"
            else:
                try:
                    self.env.load_state_dict(state["env_state"])
                    restored = True
                except ValueError as e:
                    why = str(e)
        self.episodes.load_state_dict(state, episodes=restored)
        if restored:
            self._obs = {g: np.array(a) for g, a in state["obs"].items()}
            self._hidden = torch.from_numpy(np.array(state["hidden"]))
        else:  # the env is reset at the next learn(), its levels as they were
            if why:
                print(f"resume: the episodes in {path} restart ({why})", flush=True)
            self._obs = None
            self._hidden = self.student.initial_hidden(self.env.num_envs)
            if "curriculum" not in payload["extra"]:
                print(f"resume: curriculum levels restart ({path} holds none)", flush=True)
            else:
                try:
                    self.env.load_curriculum_state(payload["extra"]["curriculum"])
                except ValueError as e:  # kinds or levels changed in the config
                    print(f"resume: curriculum levels restart: {e}", flush=True)
        set_rng_state(payload["rng"])
        self._resumed_at = self.iteration
        if self._logger is not None:
            self._logger.close()
        self._logger = None
        return payload["extra"]
