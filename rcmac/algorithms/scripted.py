"""A scripted player as a group's "algorithm": plays a policy of :mod:`rcmac.policies`,
never learns (``docs/baselines.md``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rcmac.algorithms.base import Algorithm, GroupSpec
from rcmac.algorithms.registry import register_algorithm
from rcmac.policies import EVADER_POLICIES, HUNTER_POLICIES


@dataclass
class ScriptedConfig:
    """A hand-written policy for the group (no learning): see ``docs/baselines.md``."""

    name: str = "scripted"
    # hunters: pursuit | intercept (default intercept); evader: straight | potential (straight)
    policy: str | None = None
    kwargs: dict[str, Any] = field(default_factory=dict)


@register_algorithm
class Scripted(Algorithm):
    """Plays a scripted policy from :mod:`rcmac.policies`; never learns."""

    name = "scripted"
    config_class = ScriptedConfig
    needs_env = True
    learns = False

    def __init__(self, spec: GroupSpec, cfg: ScriptedConfig, device, env=None):
        super().__init__(spec, cfg, device)
        table = HUNTER_POLICIES if spec.is_hunters else EVADER_POLICIES
        name = cfg.policy or ("intercept" if spec.is_hunters else "straight")
        if name not in table:
            raise ValueError(f"scripted policy {name!r} for {spec.group}: choose one of "
                             f"{sorted(table)}")
        self.policy = table[name].from_env(env, **dict(cfg.kwargs))

    def update(self, batch, newest=None):  # pragma: no cover - never called: learns is False
        return {}
