"""DAgger distillation of the teacher into the depth student (paper Sec. II-A, anchor_facts 8d).

EP's scheme: the student drives the simulator from the first iteration (pure DAgger, beta = 0);
the teacher labels every visited state with its action (from scan dots, with x^p_t as it acted
in training (EP: the estimator's) and the adaptation latent, as the student would have it);
after a window of `num_steps_per_window` steps one Adam step minimizes the paper's loss
mean_t ||a_hat_t - a_t||^2 with backpropagation through time over the whole window; the GRU
state carries over to the next window, detached.

`collect` rolls a window out without gradients and keeps the inputs; `update` re-runs the student
over them with gradients (same numbers as EP's on-line graph, without holding it during the
rollout).
"""
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from leeps_drake.policies.depth_backbone import DepthBackboneConfig, HeldFrames, mask_hidden
from leeps_drake.policies.student import StudentPolicy
from training.checkpoint import dataclass_from_dict, load_checkpoint, rng_state, save_checkpoint
from training.interface import BatchedEnv
from training.normalizer import ObservationNormalizer
from training.optim import adam, load_state
from training.teacher import Teacher, build_teacher
from training.train_config import TeacherTrainConfig


@dataclass
class DaggerConfig:
    """Distillation hyper-parameters (EP: 120-step windows, Adam 1e-3, grad clip 1)."""

    num_steps_per_window: int = 120  # [policy steps] per BPTT window and gradient step (5 x 24)
    learning_rate: float = 1e-3  # Adam
    max_grad_norm: float = 1.0
    # Labels use the estimator's x^p_t (True) or the true one (False); None: as the teacher
    # acted in training (ppo.use_estimated_priv). EP's teacher acted on estimated states, so
    # its labels use them; runs/teacher2's acted on true ones, and estimated ones moved its
    # labels by 0.13 action units on average (p90 0.24; stairs and rough d = 0.5, best.pt).
    teacher_estimated_priv: bool | None = None
    teacher_adapted_latent: bool = True  # labels use the adaptation latent z_hat (EP)
    train_adaptation: bool = True  # fine-tune the student's copy of phi (EP trains it)
    train_estimator: bool = False  # fine-tune the student's copy of the estimator


def dagger_loss(student_actions: torch.Tensor, teacher_actions: torch.Tensor) -> torch.Tensor:
    """mean over steps and envs of ||a_student - a_teacher||^2 (paper Sec. II-A)."""
    return (student_actions - teacher_actions).square().sum(-1).mean()


@dataclass
class DaggerWindow:
    obs: dict[str, torch.Tensor]  # (T, N, size) normalized student groups
    teacher_actions: torch.Tensor  # (T, N, A)
    dones: torch.Tensor  # (T, N) bool: the episode ended at step t
    hidden: torch.Tensor  # (1, N, gru_hidden) GRU state at the window start, detached


class DaggerTrainer:
    """One Adam optimizer over the student's trainable parts."""

    def __init__(self, student: StudentPolicy, cfg: DaggerConfig):
        self.student, self.cfg = student, cfg
        params = list(student.actor.parameters()) + list(student.depth_backbone.parameters())
        if cfg.train_adaptation and student.adaptation is not None:
            params += list(student.adaptation.parameters())
        if cfg.train_estimator and student.estimator is not None:
            params += list(student.estimator.parameters())
        trained = {id(p) for p in params}
        for p in student.parameters():  # the copies kept as the teacher had them
            p.requires_grad_(id(p) in trained)
        self.params = params
        self.optimizer = adam(params, cfg.learning_rate)

    def update(self, window: DaggerWindow) -> dict[str, float]:
        """One gradient step on the window (BPTT through the GRU)."""
        actions, _ = self.student.forward_sequence(window.obs, window.hidden, window.dones)
        loss = dagger_loss(actions, window.teacher_actions)
        self.optimizer.zero_grad()
        loss.backward()
        grad_norm = nn.utils.clip_grad_norm_(self.params, self.cfg.max_grad_norm)
        self.optimizer.step()
        return {"action_loss": loss.item(), "grad_norm": float(grad_norm)}

    def collect(self, env: BatchedEnv, teacher: Teacher, obs: dict[str, np.ndarray],
                hidden: torch.Tensor, on_step=None
                ) -> tuple[DaggerWindow, dict[str, np.ndarray], torch.Tensor]:
        """Roll the student out for a window from raw obs and GRU state `hidden`.

        Returns (window, raw obs after the window, GRU state after it) for the next call.
        on_step(rewards, dones, infos), if given, sees every env step's results (the runner's
        episode bookkeeping).
        """
        steps, n = self.cfg.num_steps_per_window, env.num_envs
        groups = self.student.input_groups
        # Allocated outside inference mode: update() backpropagates through them.
        buffers = {g: torch.zeros(steps, n, env.obs_sizes[g]) for g in groups}
        labels = torch.zeros(steps, n, env.num_actions)
        dones_buf = torch.zeros(steps, n, dtype=torch.bool)
        start_hidden = hidden.clone()
        estimated = self.cfg.teacher_estimated_priv
        if estimated is None:
            estimated = teacher.config.ppo.use_estimated_priv
        frames = HeldFrames(self.student.depth_backbone)  # a full batch at each window start
        depth_group = self.student.depth_backbone.cfg.depth_group
        with torch.inference_mode():
            for t in range(steps):
                normalized = teacher.normalize(obs)
                labels[t] = teacher.act(normalized, estimated_priv=estimated,
                                        adapted_latent=self.cfg.teacher_adapted_latent)
                actions, hidden = self.student(normalized, hidden,
                                               frames(normalized[depth_group]))
                for g in groups:
                    buffers[g][t] = normalized[g]
                obs, rewards, dones, infos = env.step(actions.numpy())
                if on_step is not None:
                    on_step(rewards, dones, infos)
                dones_buf[t] = torch.from_numpy(dones)
                hidden = mask_hidden(hidden, dones_buf[t])
        window = DaggerWindow(buffers, labels, dones_buf, start_hidden)
        return window, obs, hidden.clone()

    def state_dict(self) -> dict:
        return {"optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        load_state(self.optimizer, state["optimizer"])


def student_payload(student: StudentPolicy, trainer: DaggerTrainer, teacher: Teacher,
                    depth_cfg: DepthBackboneConfig, obs_sizes: dict[str, int], iteration: int,
                    extra: dict | None = None) -> dict[str, Any]:
    """A "student" checkpoint payload; `load_student` rebuilds the student from it alone."""
    return {"kind": "student", "model": {"student": student.state_dict()},
            "optimizer": trainer.state_dict(), "iteration": iteration, "rng": rng_state(),
            "config": {"teacher": dataclasses.asdict(teacher.config),
                       "depth": dataclasses.asdict(depth_cfg),
                       "dagger": dataclasses.asdict(trainer.cfg)},
            "normalizer": teacher.normalizer.state_dict() if teacher.normalizer else None,
            "teacher_obs_sizes": teacher.obs_sizes, "obs_sizes": dict(obs_sizes),
            "num_actions": teacher.num_actions, "extra": extra or {}}


def student_normalizer(payload: dict[str, Any]) -> ObservationNormalizer | None:
    """The student's input normalizer (its teacher's, frozen) from a student payload."""
    state = payload["normalizer"]
    if state is None:
        return None
    normalizer = ObservationNormalizer(payload["teacher_obs_sizes"], groups=list(state["stats"]))
    normalizer.load_state_dict(state)
    return normalizer


def save_student(path: str | Path, payload: dict[str, Any]) -> Path:
    return save_checkpoint(path, payload)


def load_student(path: str | Path) -> tuple[StudentPolicy, dict[str, Any]]:
    """(student in eval mode, payload); the payload's normalizer normalizes its inputs."""
    payload = load_checkpoint(path, "student")
    tcfg = dataclass_from_dict(TeacherTrainConfig, payload["config"]["teacher"])
    depth_cfg = dataclass_from_dict(DepthBackboneConfig, payload["config"]["depth"])
    actor_critic, estimator, adaptation = build_teacher(
        payload["teacher_obs_sizes"], payload["num_actions"], tcfg.policy, tcfg.estimator,
        tcfg.adaptation, tcfg.ppo.roa.enabled)
    student = StudentPolicy(actor_critic, payload["obs_sizes"], depth_cfg, adaptation=adaptation,
                            estimator=estimator)
    student.load_state_dict(payload["model"]["student"])
    return student.eval(), payload
