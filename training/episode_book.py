"""The runners' episode bookkeeping: running returns and lengths per env, the last finished
episodes', and the per-iteration sums of the env's episode summaries and logs."""
import collections

import numpy as np

from leeps_drake.episode_info import episode_items


class EpisodeBook:
    """Per-env running return and length; the last `window` finished episodes' (the logged mean
    episode reward and length)."""

    def __init__(self, num_envs: int, window: int):
        self.ep_return = np.zeros(num_envs)
        self.ep_length = np.zeros(num_envs, dtype=np.int64)
        self.returns = collections.deque(maxlen=window)
        self.lengths = collections.deque(maxlen=window)

    def track(self, rewards, dones, infos, sums: dict, counts: dict) -> None:
        """One env step's results. sums / counts gather the iteration's ``Episode/<name>``
        figures (weighted by the episodes each is over) and ``Log/<name>`` entries."""
        self.ep_return += rewards
        self.ep_length += 1
        ended = np.flatnonzero(dones)
        if len(ended):
            self.returns.extend(self.ep_return[ended].tolist())
            self.lengths.extend(self.ep_length[ended].tolist())
            self.ep_return[ended] = 0.0
            self.ep_length[ended] = 0
            # infos["episode"] holds means over the episodes that ended: weight by their count.
            for k, v, w in episode_items(infos.get("episode", {}), len(ended)):
                key = f"Episode/{k}"
                sums[key] = sums.get(key, 0.0) + float(v) * w
                counts[key] = counts.get(key, 0.0) + w
        for k, v in infos.get("log", {}).items():
            key = f"Log/{k}"
            sums[key] = sums.get(key, 0.0) + float(v)
            counts[key] = counts.get(key, 0.0) + 1

    def mean_reward(self) -> float:
        return float(np.mean(self.returns)) if self.returns else float("nan")

    def mean_length(self) -> float:
        return float(np.mean(self.lengths)) if self.lengths else float("nan")

    def restart_episodes(self) -> None:
        """Every env's episode starts over (the env was reset)."""
        self.ep_return[:] = 0.0
        self.ep_length[:] = 0

    def state_dict(self) -> dict:
        return {"ep_return": self.ep_return, "ep_length": self.ep_length,
                "returns": list(self.returns), "lengths": list(self.lengths)}

    def load_state_dict(self, state: dict, episodes: bool = True) -> None:
        """The finished episodes' figures; with `episodes`, the running ones too (their
        number must equal this book's envs)."""
        if episodes:
            self.ep_return[:] = state["ep_return"]
            self.ep_length[:] = state["ep_length"]
        self.returns.clear(), self.returns.extend(state["returns"])
        self.lengths.clear(), self.lengths.extend(state["lengths"])
