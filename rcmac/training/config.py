"""Dataclass schemas of the training job's config, registered in Hydra's ConfigStore.

``conf/config.yaml`` starts from :class:`Config` (stored as ``config_schema``), so a
mistyped or unknown key anywhere fails with Hydra's message before anything runs.
The per-group algorithm configs are validated against each algorithm's own
schema when the algorithm is built (:func:`rcmac.algorithms.parse_algo_config`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore

from rcmac.envs.config import EnvConfig, ScenarioConfig
from rcmac.envs.groups import GROUPS


@dataclass
class TrainConfig:
    """How long and how hard to train (both groups at once)."""

    episodes: int = 2000  # stop after this many finished training episodes
    max_frames: int | None = None  # or after this many env frames (games x steps)
    max_minutes: float | None = None  # or after this much wall time
    steps_per_batch: int = 8  # env steps per collected batch (x num_envs frames)
    updates_per_batch: int = 8  # gradient updates per group per collected batch
    batch_size: int = 256  # minibatch (paper Table 1)
    buffer_size: int = 100_000  # transitions per group (the paper prints 1024)
    warmup_frames: int = 2048  # transitions in the buffer before the first update
    checkpoint_every_min: float | None = 2.0  # checkpoints/ckpt_<batch>.pt on this interval
    checkpoint_every_batches: int | None = None  # ... or every this many collected batches
    keep_checkpoints: int = 3  # the newest K interval checkpoints are kept
    checkpoint_buffers: bool = True  # replay contents in checkpoints (exact resume)
    log_every_batches: int = 10
    progress: bool = True
    num_threads: int | None = None  # torch intra-op threads (None: torch's default)
    # stop once the capture rate of the last capture_window training episodes reaches this
    # (null: never); the time it took is train_summary.json's time_to_capture_rate_s
    stop_capture_rate: float | None = None
    capture_window: int = 200  # episodes in that rate (counted from capture_window // 4 on)

    def __post_init__(self):
        if self.stop_capture_rate is not None and not 0 < self.stop_capture_rate <= 1:
            raise ValueError(f"train.stop_capture_rate={self.stop_capture_rate}: must be in "
                             "(0, 1], or null")
        for name in ("episodes", "steps_per_batch", "batch_size", "buffer_size",
                     "log_every_batches", "keep_checkpoints", "capture_window"):
            if getattr(self, name) < 1:
                raise ValueError(f"train.{name}={getattr(self, name)}: must be >= 1")
        for name in ("max_frames", "checkpoint_every_batches", "num_threads"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"train.{name}={v}: must be >= 1, or null")
        for name in ("max_minutes", "checkpoint_every_min"):
            v = getattr(self, name)
            if v is not None and v <= 0:
                raise ValueError(f"train.{name}={v}: must be > 0, or null")
        if self.warmup_frames < 0:
            raise ValueError(f"train.warmup_frames={self.warmup_frames}: must be >= 0")
        if self.updates_per_batch < 0:
            raise ValueError(f"train.updates_per_batch={self.updates_per_batch}: must be >= 0")
        if self.warmup_frames > self.buffer_size:
            raise ValueError(
                f"train.warmup_frames={self.warmup_frames} > train.buffer_size={self.buffer_size}:"
                " the buffer would never fill enough to start learning; lower warmup_frames")


@dataclass
class EvalConfig:
    """The test episodes after training, and ``rcmac-eval``."""

    episodes: int = 500
    # sample from the policies, as in training: with deterministic policies every game from
    # the scenario's fixed start is the same game, and 500 test episodes would be one
    deterministic: bool = False
    hunters: str | None = None  # replace the hunters by a scripted policy: pursuit | intercept
    evader: str | None = None  # replace the evader by a scripted policy: straight | potential
    trajectories: int = 4  # games drawn in figures/trajectories.png
    seed: int = 12345
    # also play each learned group against every scripted opponent (eval_vs_scripted/)
    scripted_opponents: bool = False
    scripted_episodes: int = 200

    def __post_init__(self):
        for name in ("episodes", "scripted_episodes", "trajectories"):
            if getattr(self, name) < (0 if name == "trajectories" else 1):
                raise ValueError(f"eval.{name}={getattr(self, name)}: must be >= "
                                 f"{0 if name == 'trajectories' else 1}")


@dataclass
class LoggerConfig:
    """CSV always; wandb when ``backend: wandb`` (offline unless ``mode: online``);
    TensorBoard (torchrl's ``TensorboardLogger``, into ``RUN/tensorboard``) when
    ``backend: tensorboard``."""

    backend: str = "csv"
    project: str = "rcmac"
    entity: str | None = None
    mode: str = "offline"
    run_name: str | None = None
    tags: list[str] = field(default_factory=list)
    group: str | None = None  # wandb group (null: a sweep's runs share the sweep folder's name)
    job_type: str = "train"
    init_timeout_s: float = 30.0  # give up on wandb (and log CSV only) after this long

    def __post_init__(self):
        import importlib.util

        if self.init_timeout_s <= 0:
            raise ValueError(f"logger.init_timeout_s={self.init_timeout_s}: must be > 0")
        if self.backend not in ("csv", "wandb", "tensorboard"):
            raise ValueError(f"logger.backend={self.backend!r}: csv, wandb or tensorboard")
        if self.backend != "csv" and importlib.util.find_spec(self.backend) is None:
            raise ValueError(f"logger.backend={self.backend}: {self.backend} is not installed "
                             f"(pip install 'rcmac[{self.backend}]')")
        if self.mode not in ("offline", "online", "disabled"):
            raise ValueError(f"logger.mode={self.mode!r}: offline, online or disabled")


@dataclass
class Config:
    """The whole job: ``rcmac-train`` composes it from ``conf/``."""

    seed: int = 0
    device: str = "cpu"
    run_dir: str = "."
    resume: str | None = None  # a run folder (or checkpoint) to continue: rcmac-train resume=DIR
    env: EnvConfig = field(default_factory=EnvConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    algo: dict[str, Any] = field(default_factory=dict)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


@dataclass
class EvalJobConfig:
    """``rcmac-eval checkpoint=PATH episodes=500``."""

    checkpoint: str = "???"
    episodes: int = 500
    deterministic: bool = False
    hunters: str | None = None
    evader: str | None = None
    trajectories: int = 4
    seed: int = 12345
    out_dir: str | None = None  # default: <run>/eval next to the checkpoint's run
    device: str = "cpu"
    video: bool = False  # also an animation (video_format) and an HTML 3-D viewer of the games
    video_format: str = "gif"  # gif | mp4


class ConfigError(ValueError):
    """A config value is wrong: the message names the key, the value and what is allowed."""


def validate_config(cfg) -> None:
    """Check every group of a composed training config, before anything runs.

    Hydra has already refused unknown keys and wrong types; this runs each schema's range
    checks (the dataclasses' ``__post_init__``), builds the scenario, and validates each
    group's algorithm config against its algorithm's schema. Raises :class:`ConfigError`
    with a one-line message.
    """
    from omegaconf import OmegaConf

    from rcmac.algorithms import parse_algo_config
    from rcmac.envs.config import check_device, make_scenario

    def check(key, fn, strip=()):
        try:
            fn()
        except ConfigError:
            raise
        except (ValueError, TypeError) as err:
            msg = str(err).splitlines()[0]
            for prefix in strip:  # "reward: holding_near=..." -> "env.reward.holding_near=..."
                if msg.startswith(prefix):
                    msg = f"{key}.{msg[len(prefix):]}"
            raise ConfigError(msg if msg.startswith(key) else f"{key}: {msg}") from err

    check("env.game", lambda: OmegaConf.to_object(cfg.env.game),
          strip=("invalid game parameters: ",))
    check("env.reward", lambda: OmegaConf.to_object(cfg.env.reward), strip=("reward: ",))
    for key in ("env", "scenario", "train", "eval", "logger"):
        check(key, lambda k=key: OmegaConf.to_object(cfg[k]))
    check("scenario", lambda: make_scenario(cfg.scenario))
    check("device", lambda: check_device(cfg.device, "device"))
    if int(cfg.seed) < 0:
        raise ConfigError(f"seed={cfg.seed}: must be >= 0")
    algo = OmegaConf.to_container(cfg.algo, resolve=True)
    for group in GROUPS:
        if group not in algo:
            raise ConfigError(f"algo.{group} is missing: give each group an algorithm (e.g. "
                              f"algo=rcmac, or agent@algo.{group}=maddpg)")
        check(f"algo.{group}", lambda group=group: parse_algo_config(algo[group], group))


def register_configs() -> None:
    """The schemas, and a config for every entry-point plugin algorithm: ``algo=<name>``
    (both groups) and ``agent@algo.<group>=<name>`` (one group) then work like the built-in
    ones, with the plugin's config dataclass as the schema."""
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(name="eval_schema", node=EvalJobConfig)
    from omegaconf import OmegaConf

    from rcmac.algorithms import load_plugins

    for name, cls in load_plugins().items():
        node = OmegaConf.structured(cls.config_class)
        cs.store(group="agent", name=name, node=node)
        cs.store(group="algo", name=name, node={g: node for g in GROUPS})
