"""Config dataclasses of a training run (the policy, estimator, adaptation and PPO parts live
next to their modules). A run's resolved config is embedded in every checkpoint."""

from dataclasses import dataclass, field

from leeps_drake.checks import check_number
from leeps_drake.policies.actor_critic import PolicyConfig
from leeps_drake.policies.adaptation import AdaptationConfig
from leeps_drake.policies.estimator import EstimatorConfig
from training.ppo import PPOConfig


@dataclass
class RunnerConfig:
    """Seeding, observation normalization, logging and checkpoint knobs of OnPolicyRunner."""

    seed: int = 1  # seeds torch, numpy and python random before the networks are built
    save_every: int = 50  # [iterations] between last.pt writes
    normalize_observations: bool = True  # running mean/std per group
    normalizer_clip: float = 10.0  # normalized values are clipped to +-this
    reward_window: int = 100  # [episodes] in the logged mean episode reward / length
    tensorboard: bool = True  # also log to <run_dir>/tb when tensorboard is installed
    print_progress: bool = True  # one line per iteration
    # torch intra-op threads, set process-wide by the runner (0 = leave torch's default). The
    # networks are small: on 2 cores shared with env workers, 2 threads ran the toy PPO test
    # 12x slower than 1 (spinning threads contend with the simulator).
    torch_threads: int = 1
    # Thread counts to time for the PPO update (training/threads.py); the runner keeps the
    # fastest and goes back to torch_threads after each update. Empty: torch_threads throughout.
    # More than one choice makes the run timing-dependent (not bit-reproducible on resume).
    update_threads: list[int] = field(default_factory=list)

    def validate(self):
        check_number("runner.save_every", self.save_every, low=1, integer=True)
        check_number("runner.reward_window", self.reward_window, low=1, integer=True)
        check_number("runner.normalizer_clip", self.normalizer_clip, low=0.0, low_open=True)
        check_number("runner.torch_threads", self.torch_threads, low=0, integer=True)
        for t in self.update_threads:
            check_number("runner.update_threads", t, low=1, integer=True)


@dataclass
class TeacherTrainConfig:
    """Everything a teacher run needs; embedded in every checkpoint."""

    runner: RunnerConfig = field(default_factory=RunnerConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
