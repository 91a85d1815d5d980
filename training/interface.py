"""The contract between the training core and an environment: `BatchedEnv`.

The Drake env (`leeps_drake/env.py`) and the toy env (`training/toy_env.py`) both follow it; the
runner only ever calls what is listed here.

Observations are named groups, each a flat float32 array (num_envs, obs_sizes[name]). The LEEPS
groups (paper Sec. II-A) are:

=========  =====================================================================================
proprio    x_t, onboard proprioception
priv       x^p_t, privileged robot state (e.g. base linear velocity); s_t = [x_t, x^p_t]
scan       m_t, terrain scan dots (multi-resolution grid), heights relative to the base
apex       n_t, apex (overhang) scan dots, heights relative to the base
factors    e_t, environment factors (mass, friction, motor strength, ...)
history    H stacked proprio frames, H * size(proprio) values, oldest first
depth      I_t, the student's depth image, image_height * image_width values, row-major
=========  =====================================================================================

An env may provide only some groups; the networks read the groups their configs name, and a
missing one is an error naming the groups the env has.
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

ObsDict = dict[str, np.ndarray]


@runtime_checkable
class BatchedEnv(Protocol):
    """N environments stepped together on numpy arrays, auto-resetting on done.

    `step` infos:
      * ``infos["time_outs"]``: (N,) bool, the dones that were cut, not ended (a time-out the
        policy cannot see coming, a broken episode), where the learner bootstraps the value
        (LeepsEnv: ``termination.bootstrap_time_outs``);
      * ``infos["episode"]``: dict name -> float, means over the episodes that ended this step
        (empty when none ended), logged as ``Episode/<name>`` (e.g. per reward term); an entry
        ``n/<name>`` gives the number of episodes the mean of <name> is over (an env gives it
        where that is not all of them: success/<kind>, the episodes of that kind; a merged
        summary gives it for every figure; leeps_drake/episode_info.py);
      * optionally ``infos["log"]``: dict name -> float, per-step scalars averaged per iteration.

    Optional, for PPO's bounds loss (``ppo.bounds_loss_coef``; the runner checks with getattr):
    ``action_bounds``, a (2, num_actions) array [lower; upper] of the actions that have an
    effect (beyond them the env saturates them, so their noise moves nothing).

    Optional, for PPO's mirror loss (``ppo.mirror_loss_coef``; asked for only when it is on):
    ``mirror``, a dict name -> (index, sign) for every group the actor reads and for "actions":
    the left-right mirror image of x is ``sign * x[:, index]`` (a signed permutation that undoes
    itself; leeps_drake/symmetry.py builds the A1's).

    Optional, for an exact resume (the runner checks with hasattr): ``state_dict() -> dict`` and
    ``load_state_dict(state: dict) -> None``, the env's full state (RNG, episode clocks,
    curriculum). The dict may hold numpy arrays, python scalars, strings, lists and dicts.
    Without them, a resumed run resets the env; so does one whose load_state_dict raises
    ValueError (a state that does not fit this env: the runner prints why and goes on).
    """

    num_envs: int
    num_actions: int
    obs_sizes: dict[str, int]

    def reset(self) -> ObsDict:
        """Reset every env; the first observations."""
        ...

    def step(self, actions: np.ndarray) -> tuple[ObsDict, np.ndarray, np.ndarray, dict[str, Any]]:
        """Apply actions (N, num_actions) float32; (obs, rewards (N,) float32, dones (N,) bool,
        infos). For a done env, obs is the first observation of its next episode."""
        ...
