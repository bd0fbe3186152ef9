"""A learned correction on top of a scripted player: the residual policy
(docs/training.md#residual).

The group's action is ``clip(a_base + scale * r, -1, 1)``, where ``a_base`` is a scripted
player's action at the same state and ``r`` in [-1, 1] is what the learned actor outputs
(residual policy learning: Silver, Allen, Tenenbaum, Kaelbling 2018; Johannink et al.
2019). A learner starts from the scripted player's play (its actor's mean is near zero at
initialisation) and learns only what to change. The scripted player is part of the
environment as the learner sees it: its critic and replay hold ``r`` (recovered from the
played action by :func:`residual_of`, so games played by anyone else, a snapshot or a
scripted player, are learned from as well), while the other groups see the action played.
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


def check_residual_scale(scale) -> None:
    """``scale``: a number > 0, or a list of numbers >= 0, one per action component, at least
    one of them > 0 (``algo.<group>.residual_scale``)."""
    many = isinstance(scale, (list, tuple))
    values = list(scale) if many else [scale]
    ok = bool(values) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                              and math.isfinite(v) for v in values)
    if not ok or (not many and not scale > 0) or any(v < 0 for v in values) \
            or not any(v > 0 for v in values):
        raise ValueError(f"residual_scale={scale}: must be > 0, or a list of one number >= 0 "
                         "per action component (forward speed, vertical speed, heading) with "
                         "at least one > 0")


class ResidualPolicy(TensorDictModuleBase):
    """``policy``'s action ``r`` added, times ``scale``, to ``base``'s action at the same state;
    the sum is clipped to the action box [-1, 1]. ``policy``'s action goes to
    ``(group, "residual")`` beside it. ``scale``: a number > 0, or one number >= 0 per action
    component (0: that component is the base's, whatever ``r`` is)."""

    def __init__(self, group: str, policy: TensorDictModuleBase, base: TensorDictModuleBase,
                 scale):
        super().__init__()
        check_residual_scale(scale)
        values = torch.as_tensor(scale, dtype=torch.float32)
        self.group, self.policy, self.base = group, policy, base
        self.register_buffer("scale", values, persistent=False)  # from the config, not the weights
        self.action_key = (group, "action")
        self.in_keys = list(dict.fromkeys([*policy.in_keys, *base.in_keys]))
        self.out_keys = list(dict.fromkeys([*policy.out_keys, (group, "residual")]))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        base = self.base(tensordict.clone(False)).get(self.action_key)
        out = self.policy(tensordict)
        r = out.get(self.action_key)
        out.set((self.group, "residual"), r)
        out.set(self.action_key, (base + self.scale * r).clamp(-1.0, 1.0))
        return out


def residual_of(action: torch.Tensor, base: torch.Tensor, scale) -> torch.Tensor:
    """The correction ``r`` in [-1, 1] that, added to ``base`` times ``scale``, plays
    ``action``: the learned policy's own output where the sum was inside the action box; 0 in
    a component whose scale is 0 (nothing there is the learner's)."""
    scale = torch.as_tensor(scale, dtype=action.dtype, device=action.device)
    free = scale > 0
    r = (action - base) / torch.where(free, scale, torch.ones_like(scale))
    return torch.where(free, r, torch.zeros_like(r)).clamp(-1.0, 1.0)
