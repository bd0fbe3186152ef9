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
from rcmac.envs.params import GameParams, RewardParams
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
    hunter_v_max: float | None = None
    evader_v_max: float | None = None
    hunter_starts: list[list[float]] | None = None
    evader_start: list[float] | None = None


@dataclass
class EnvConfig:
    """The batched game: how many games, where, and its rules and rewards."""

    num_envs: int = 64
    device: str = "cpu"
    compile_step: bool = False
    game: GameParams = field(default_factory=GameParams)
    reward: RewardParams = field(default_factory=RewardParams)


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
