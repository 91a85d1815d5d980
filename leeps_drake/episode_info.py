"""Merging the episode summaries (infos["episode"]) and logs (infos["log"]) of several envs.

Each figure of a step's infos["episode"] is a mean over the episodes that ended in that step;
an entry "n/<name>" gives the number of episodes the mean of <name> is over (an env gives it
where that is not all of them, success/<kind>: that kind's; a merged summary for every figure). training/interface.py's BatchedEnv describes the
contract; this module has no dependencies, so that leeps_drake's vec envs and the training
runner share it.
"""


def episode_items(info: dict[str, float], ended: int):
    """(name, mean, weight) of each figure of a step's infos["episode"]: the mean is over
    `weight` episodes, the step's `ended` ones unless the env gives "n/<name>" (success/<kind>:
    over that kind's). The "n/" entries are weights, not figures."""
    for name, v in info.items():
        if not name.startswith("n/"):
            yield name, v, info.get(f"n/{name}", ended)


def merge_episode_infos(parts) -> dict[str, float]:
    """One infos["episode"] from several envs' (infos["episode"], episodes ended) of one step,
    each figure weighted by the episodes it is over; with the "n/" weights of the merged
    figures, so that a later merge weights them right too."""
    sums: dict[str, float] = {}
    weights: dict[str, float] = {}
    for info, ended in parts:
        for name, v, w in episode_items(info, ended):
            sums[name] = sums.get(name, 0.0) + v * w
            weights[name] = weights.get(name, 0.0) + w
    out = {name: sums[name] / w for name, w in weights.items() if w > 0}
    out.update({f"n/{name}": weights[name] for name in out})
    return out


def merge_logs(logs) -> dict[str, float]:
    """One infos["log"] from several envs' of one step: "max_*" entries (max_level/<kind>) keep
    the largest, the rest average over the envs that report them."""
    out: dict[str, float] = {}
    count: dict[str, int] = {}
    for log in logs:
        for name, v in log.items():
            if name.startswith("max_"):
                out[name] = max(out.get(name, -float("inf")), v)
                count[name] = 1
            else:
                out[name] = out.get(name, 0.0) + v
                count[name] = count.get(name, 0) + 1
    return {name: v / count[name] for name, v in out.items()}
