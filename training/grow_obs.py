"""Grow a teacher checkpoint's observation groups to a new config's sizes, preserving its policy.

    python training/grow_obs.py --checkpoint runs/teacher2/last.pt \
        --config training/configs/teacher.yaml [--set "{...}"] [--out grown.pt]

For a config that appends entries to an observation group (a second apex scan grid, say), so
that a trained run can go on with the new inputs instead of starting over. Every first layer
that reads a grown group gets zero weights for the new entries, so the grown policy, value and
latents equal the old ones for any values of those entries. Adam's first moments there are zero
and its second moments each row's mean over the segment's old columns (zeros would make the first
steps on the new weights ~3x the learning rate). The normalizer's statistics for the new entries
are the group's average entry; the group shares one sample count, so after a long run they barely
move again: fine for entries distributed like the old ones (more scan dots), not otherwise. The
checkpoint's obs_sizes, env config and config text become the new config's, and a saved env
state (with its old-width observations) is dropped, so the env resets on resume. Only the
actor-critic may read a grown group (the estimator and the adaptation module read the history,
which cannot grow here), and the config's policy must be the checkpoint's. Writes atomically over --checkpoint unless --out is given; `train.py --resume` then
continues with the new config.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from leeps_drake.config import dump_config, load_config  # noqa: E402
from leeps_drake.env import LeepsEnv  # noqa: E402
from training.checkpoint import dataclass_from_dict, load_checkpoint, save_checkpoint  # noqa: E402
from training.teacher import build_teacher  # noqa: E402
from training.train import TrainRunConfig  # noqa: E402
from training.train_config import TeacherTrainConfig  # noqa: E402


def first_layer_inputs(actor_critic, obs_sizes) -> dict[str, list[tuple[str, int]]]:
    """Name of each first-layer weight of the actor-critic -> its input as (segment, size) in
    column order; segments are observation groups or fixed-size latents ("latent:y")."""
    out = {}
    for name in ("scan_encoder", "apex_encoder", "factor_encoder"):
        enc = getattr(actor_critic, name)
        if enc is not None:
            out[f"{name}.net.0.weight"] = [(enc.group, obs_sizes[enc.group])]
    state = [(g, obs_sizes[g]) for g in actor_critic.state_groups]
    latents = [(f"latent:{k}", n) for k, n in actor_critic.latent_sizes().items()]
    out["actor.0.weight"] = state + latents
    out["critic.0.weight"] = [(g, obs_sizes[g]) for g in actor_critic.critic_groups]
    return out


def grow_columns(w: torch.Tensor, old: list[tuple[str, int]], new: list[tuple[str, int]],
                 fill_mean: bool = False) -> torch.Tensor:
    """w (out, sum of old sizes) -> (out, sum of new sizes): each segment's old columns in place,
    its added columns (at the segment's end) zero, or with fill_mean each row's mean over the
    segment's old columns."""
    out = torch.zeros(w.shape[0], sum(n for _, n in new), dtype=w.dtype)
    i = j = 0
    for (name, n_old), (name_new, n_new) in zip(old, new, strict=True):
        assert name == name_new and n_new >= n_old
        out[:, j:j + n_old] = w[:, i:i + n_old]
        if fill_mean and n_new > n_old and n_old > 0:
            out[:, j + n_old:j + n_new] = w[:, i:i + n_old].mean(dim=1, keepdim=True)
        i, j = i + n_old, j + n_new
    return out


def grow(payload: dict, cfg: TrainRunConfig) -> tuple[dict, dict[str, tuple[int, int]]]:
    """The grown payload and {group: (old size, new size)} of the groups that grew."""
    old_sizes = dict(payload["obs_sizes"])
    new_sizes = dict(LeepsEnv.observation_sizes(cfg.env))
    if set(new_sizes) != set(old_sizes):
        raise ValueError(f"the config's observation groups {sorted(new_sizes)} are not the "
                         f"checkpoint's {sorted(old_sizes)}")
    shrunk = [g for g in new_sizes if new_sizes[g] < old_sizes[g]]
    if shrunk:
        raise ValueError(f"groups {shrunk} would shrink ({old_sizes} -> {new_sizes}); only "
                         f"growth is supported")
    grown = {g: (old_sizes[g], new_sizes[g]) for g in new_sizes if new_sizes[g] > old_sizes[g]}
    if not grown:
        return payload, grown
    teacher_cfg = dataclass_from_dict(TeacherTrainConfig, payload["config"])
    if teacher_cfg.policy != cfg.teacher.policy:
        raise ValueError("the config's teacher.policy differs from the checkpoint's; grow_obs.py "
                         "only adds inputs")
    num_actions = int(payload["num_actions"])
    old_ac, est, ada = build_teacher(old_sizes, num_actions, teacher_cfg.policy,
                                     teacher_cfg.estimator, teacher_cfg.adaptation,
                                     teacher_cfg.ppo.roa.enabled)
    for module, name, groups in (
            (est, "estimator", (teacher_cfg.estimator.input_group,
                                teacher_cfg.estimator.target_group)),
            (ada, "adaptation module", (teacher_cfg.adaptation.input_group,))):
        for g in groups:
            if module is not None and g in grown:
                raise ValueError(f"the {name} reads group {g!r}, which grows; not supported")
    old_ac.load_state_dict(payload["model"]["actor_critic"])
    new_ac, _, _ = build_teacher(new_sizes, num_actions, teacher_cfg.policy,
                                 teacher_cfg.estimator, teacher_cfg.adaptation,
                                 teacher_cfg.ppo.roa.enabled)
    old_inputs = first_layer_inputs(old_ac, old_sizes)
    new_inputs = first_layer_inputs(new_ac, new_sizes)
    state = dict(payload["model"]["actor_critic"])
    names = [n for n, _ in old_ac.named_parameters()]
    adam = payload["optimizer"]["optimizer"]
    for name, tensor in list(state.items()):
        if name in old_inputs and old_inputs[name] != new_inputs[name]:
            state[name] = grow_columns(tensor, old_inputs[name], new_inputs[name])
            moments = adam["state"].get(names.index(name), {})
            for key in ("exp_avg", "exp_avg_sq"):
                if key in moments:
                    moments[key] = grow_columns(moments[key], old_inputs[name],
                                                new_inputs[name], fill_mean=key == "exp_avg_sq")
    new_ac.load_state_dict(state)  # every other shape must already fit
    norm = payload["normalizer"]
    if norm is not None:
        for g, (n_old, n_new) in grown.items():
            if g in norm["stats"]:
                s = norm["stats"][g]
                for key in ("mean", "m2"):
                    a = np.asarray(s[key])
                    s[key] = np.concatenate([a, np.full(n_new - n_old, a.mean(), a.dtype)])
    runner_state = {k: v for k, v in payload["runner_state"].items()
                    if k not in ("env_state", "obs")}
    payload = {**payload, "obs_sizes": new_sizes, "runner_state": runner_state,
               "model": {**payload["model"], "actor_critic": state},
               "config_text": dump_config(cfg),
               "extra": {**payload["extra"], "env_config": dump_config(cfg.env)}}
    return payload, grown


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True, help="a teacher checkpoint")
    ap.add_argument("--config", type=Path, required=True, help="the new config (TrainRunConfig)")
    ap.add_argument("--set", dest="overrides", default=None, help="YAML merged over the config")
    ap.add_argument("--out", type=Path, default=None, help="default: over --checkpoint")
    args = ap.parse_args(argv)
    try:
        payload = load_checkpoint(args.checkpoint, "teacher")
        cfg = load_config(TrainRunConfig, args.config, args.overrides)
        payload, grown = grow(payload, cfg)
    except (ValueError, FileNotFoundError) as e:
        raise SystemExit(f"grow_obs.py: error: {e}")
    if not grown:
        print(f"{args.checkpoint}: every group already has the config's size; nothing written")
        return
    out = args.out or args.checkpoint
    save_checkpoint(out, payload)
    print(f"{args.checkpoint} -> {out}: " + ", ".join(f"{g} {a} -> {b}"
                                                     for g, (a, b) in grown.items()))


if __name__ == "__main__":
    main()
