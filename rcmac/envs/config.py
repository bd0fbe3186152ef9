"""Config-side view of the game: Hydra schemas and the one function that reads them.

``conf/env/*.yaml`` and ``conf/scenario/*.yaml`` are validated against
:class:`EnvConfig` and :class:`ScenarioConfig`; :func:`make_env` turns them into
an :class:`~rcmac.envs.AUVHuntEnv`. Nothing else in the package reads config.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import DictConfig, OmegaConf

from rcmac.envs.auv_hunt import AUVHuntEnv
from rcmac.envs.params import GameParams, RewardParams, check_finite
from rcmac.envs.scenarios import get_scenario


@dataclass
class ScenarioConfig:
    """Which scenario, and what to change in it.

    ``name`` is ``A``, ``B``, ``C`` or ``random``; ``n_hunters`` only for ``random``.
    The optional fields override the scenario's own values when set.
    """

    name: str = "A"
    n_hunters: int | None = None
    start_jitter: float = 0.0
    random_margin: float = 20.0
    start_scale: float = 1.0  # hunters start at this share of their distance to the evader
    hunter_v_max: float | None = None
    evader_v_max: float | None = None
    hunter_starts: list[Any] | None = None  # [[x, y, z], ...] (ints or floats)
    evader_start: list[float] | None = None

    def __post_init__(self):
        from rcmac.envs.scenarios import SCENARIOS

        if self.hunter_starts is not None:
            try:
                self.hunter_starts = [[float(x) for x in p] for p in self.hunter_starts]
            except (TypeError, ValueError):
                raise ValueError(f"scenario.hunter_starts={self.hunter_starts}: a list of "
                                 "(x, y, z) positions in metres") from None
        check_finite(self, "scenario.")
        if str(self.name).upper() not in {s.upper() for s in SCENARIOS}:
            raise ValueError(f"scenario.name={self.name!r}: one of {', '.join(SCENARIOS)}")
        if self.n_hunters is not None and self.n_hunters < 1:
            raise ValueError(f"scenario.n_hunters={self.n_hunters}: the game needs at least "
                             "1 hunter")
        if self.start_jitter < 0:
            raise ValueError(f"scenario.start_jitter={self.start_jitter}: must be >= 0 (m)")
        if not 0 < self.start_scale <= 1:
            raise ValueError(f"scenario.start_scale={self.start_scale}: must be in (0, 1] "
                             "(the share of each hunter's start distance to the evader kept)")
        if self.random_margin < 0:
            raise ValueError(f"scenario.random_margin={self.random_margin}: must be >= 0 (m)")
        for name in ("hunter_v_max", "evader_v_max"):
            v = getattr(self, name)
            if v is not None and v <= 0:
                raise ValueError(f"scenario.{name}={v}: must be > 0 (m/s)")


@dataclass
class EnvConfig:
    """The batched game: how many games, where, and its rules and rewards."""

    num_envs: int = 64
    device: str = "cpu"
    compile_step: bool = False
    game: GameParams = field(default_factory=GameParams)
    reward: RewardParams = field(default_factory=RewardParams)

    def __post_init__(self):
        if self.num_envs < 1:
            raise ValueError(f"env.num_envs={self.num_envs}: must be >= 1 (games run at once)")
        check_device(self.device, "env.device")


def check_device(device: str, key: str) -> None:
    """``device`` must name a torch device that this machine has."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"{key}={device!r}: not a torch device (cpu, cuda, cuda:1, ...)") from err
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"{key}={device!r}: no CUDA device is available here; use cpu")


def to_plain(cfg: Any) -> Any:
    """A DictConfig as plain (resolved) containers; anything else as it is."""
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


def make_scenario(scenario: ScenarioConfig | DictConfig | dict):
    """Build the :class:`~rcmac.envs.Scenario` a scenario config describes."""
    s = to_plain(scenario)
    if not isinstance(s, dict):
        s = {k: getattr(s, k) for k in ScenarioConfig.__dataclass_fields__}
    s = dict(s)
    name = s.pop("name")
    n_hunters = s.pop("n_hunters", None)
    overrides = {k: v for k, v in s.items() if v is not None}
    return get_scenario(name, n_hunters=n_hunters, **overrides)


def make_env(
    env: EnvConfig | DictConfig | dict,
    scenario: ScenarioConfig | DictConfig | dict,
    *,
    seed: int | None = None,
    **overrides,
) -> AUVHuntEnv:
    """Build the env from config; ``overrides`` replace top-level env fields (e.g. num_envs)."""
    e = to_plain(env)
    if not isinstance(e, dict):
        e = {"num_envs": e.num_envs, "device": e.device, "compile_step": e.compile_step,
             "game": e.game, "reward": e.reward}
    e = {**e, **overrides}
    game = e["game"] if isinstance(e["game"], GameParams) else GameParams(**e["game"])
    reward = e["reward"] if isinstance(e["reward"], RewardParams) else RewardParams(
        **e["reward"])
    return AUVHuntEnv(
        make_scenario(scenario), num_envs=e["num_envs"], device=e["device"],
        game=game, reward=reward, seed=seed, compile_step=e.get("compile_step", False),
    )
