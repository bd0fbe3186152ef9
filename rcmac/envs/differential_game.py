"""ROMMEO's differential "max of two quadratics" game as a batched TorchRL env (docs/algorithm.md#differential-game).

Two agents in one group (``"agents"``, shape ``[num_envs, 2]``) play one step from a
constant observation. Actions ``a`` in [-1, 1] are scaled by ``action_scale`` (10) and both
agents receive ``max(f1, f2)`` with

    f1 = 0.8 * (-(a1 + 5)^2 / 3 - (a2 + 5)^2 / 3)      (local maximum 0 at (-5, -5))
    f2 = -(a1 - 5)^2 - (a2 - 5)^2 + 10                  (global maximum 10 at (5, 5))

An algorithm check independent of the AUV game: a method that models its partner should
find the global optimum, while MADDPG tends to settle at the local one.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

__all__ = ["DifferentialGameEnv", "max_of_two_quadratics"]


def max_of_two_quadratics(a1: torch.Tensor, a2: torch.Tensor) -> torch.Tensor:
    """The shared reward at physical actions ``a1, a2`` (in [-10, 10])."""
    f1 = 0.8 * (-((a1 + 5.0) ** 2) / 3.0 - ((a2 + 5.0) ** 2) / 3.0)
    f2 = -((a1 - 5.0) ** 2) - (a2 - 5.0) ** 2 + 10.0
    return torch.maximum(f1, f2)


class DifferentialGameEnv(EnvBase):
    """The one-step, two-agent differential game, ``num_envs`` games at once.

    Args:
        num_envs: games per step (the env's batch size).
        device: torch device.
        group: name of the agents' group. Default ``"agents"``.
        action_scale: physical action = ``action_scale * clip(action, -1, 1)``. Default 10.
        seed: optional seed (the game itself is deterministic).

    Keys: ``(group, "observation")`` ``[B, 2, 1]`` (constant ones), ``(group, "action")``
    ``[B, 2, 1]`` in [-1, 1], ``(group, "reward")``, ``(group, "done")``,
    ``(group, "terminated")`` ``[B, 2, 1]``; root ``"state"`` ``[B, 1]`` (constant, for
    centralised critics), ``"done"``, ``"terminated"``, ``"truncated"`` ``[B, 1]``. Every
    step ends the game (``terminated=True``).
    """

    n_agents = 2
    batch_locked = True

    def __init__(
        self,
        num_envs: int = 1,
        device: str | torch.device = "cpu",
        *,
        group: str = "agents",
        action_scale: float = 10.0,
        seed: int | None = None,
    ):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs={num_envs}: must be >= 1")
        self.num_envs = int(num_envs)
        self.group = group
        self.action_scale = float(action_scale)
        super().__init__(device=device, batch_size=torch.Size([self.num_envs]))
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    def _make_specs(self) -> None:
        B, n, dev, g = self.num_envs, self.n_agents, self.device, self.group
        self.observation_spec = Composite(
            {g: Composite(observation=Unbounded((B, n, 1), device=dev), shape=(B, n), device=dev)},
            state=Unbounded((B, 1), device=dev),
            shape=(B,), device=dev,
        )
        self.action_spec = Composite(
            {g: Composite(action=Bounded(-1.0, 1.0, (B, n, 1), device=dev), shape=(B, n),
                          device=dev)},
            shape=(B,), device=dev,
        )
        self.reward_spec = Composite(
            {g: Composite(reward=Unbounded((B, n, 1), device=dev), shape=(B, n), device=dev)},
            shape=(B,), device=dev,
        )
        flag = lambda *s: Categorical(2, s, dtype=torch.bool, device=dev)  # noqa: E731
        self.done_spec = Composite(
            {g: Composite(done=flag(B, n, 1), terminated=flag(B, n, 1), shape=(B, n), device=dev)},
            done=flag(B, 1), terminated=flag(B, 1), truncated=flag(B, 1),
            shape=(B,), device=dev,
        )

    def _set_seed(self, seed: int | None) -> None:
        self._seed = seed  # nothing random in the game

    def _output(self, done: bool, reward: torch.Tensor | None) -> TensorDict:
        B, n, dev = self.num_envs, self.n_agents, self.device
        flag = torch.full((B, 1), done, dtype=torch.bool, device=dev)
        group = {
            "observation": torch.ones(B, n, 1, device=dev),
            "done": flag.unsqueeze(-1).expand(B, n, 1).clone(),
            "terminated": flag.unsqueeze(-1).expand(B, n, 1).clone(),
        }
        if reward is not None:
            group["reward"] = reward
        return TensorDict(
            {
                self.group: TensorDict(group, batch_size=(B, n), device=dev),
                "state": torch.ones(B, 1, device=dev),
                "done": flag, "terminated": flag.clone(), "truncated": torch.zeros_like(flag),
            },
            batch_size=(B,), device=dev,
        )

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        return self._output(False, None)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = tensordict.get((self.group, "action"))
        if not torch.isfinite(a).all():
            raise ValueError(f"non-finite action for group {self.group!r}")
        x = a.clamp(-1.0, 1.0) * self.action_scale  # [B, 2, 1]
        r = max_of_two_quadratics(x[:, 0], x[:, 1])  # [B, 1]
        reward = r.unsqueeze(1).expand(self.num_envs, self.n_agents, 1).clone()
        return self._output(True, reward)
