"""A scripted hunter that plans a few steps ahead against the evasive evader's rule
(docs/baselines.md#lookahead).

Neither the pursuit nor the intercept hunters catch the evasive evader in A: its break turn
across the hunter's line of approach near contact makes the faster hunter overshoot
(:class:`~rcmac.policies.scripted.EvasiveEvader`). :class:`LookaheadHunters` knows that rule:
within ``radius`` of the evader a hunter tries every one of the 27 corner-and-centre actions
(each component -1, 0 or 1), holds it for ``steps`` steps with the evader's rule played
against it through the game's own kinematics (:func:`rcmac.envs.steering.step_vehicles`, paper
eq. 20-21), and takes the action whose path comes closest to the evader (the nearest point
of each step's path, as contact is decided, docs/game.md#outcomes); farther away it is the
intercept hunter. The other hunters hold their intercept actions in its plan.

It is a guide for the hunters' imitation term against the evasive evader
(``train.imitate.hunters={policy: lookahead, against: [evasive]}``, docs/training.md#imitation)
and a stronger scripted hunter for testing an evader.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

from rcmac.envs.params import GameParams
from rcmac.envs.physics import closest_approach
from rcmac.envs.steering import VehicleLimits, step_vehicles
from rcmac.policies.scripted import EvasiveEvader, InterceptHunters, ScriptedPolicy


class LookaheadHunters(InterceptHunters):
    """Near the evader, the constant action whose ``steps`` steps against the evader's rule
    come closest to it; farther away, the intercept hunter.

    Args:
        limits, box: as :class:`~rcmac.policies.scripted.InterceptHunters`; its other
            arguments (``horizon``, ``terminal_radius``, the separation push) go in
            ``**intercept``.
        model: the evader's rule the plan is played against, or several (default: the
            evasive evader with the default game's limits; :meth:`from_env` gives it the
            env's).
        combine: with several models, a candidate's score is the ``max`` (the worst case) or
            the ``mean`` of its nearest approach against each.
        steps: how many steps each candidate action is held in the plan.
        radius: within this distance (m) of the evader a hunter plans; beyond it, intercepts.
    """

    def __init__(self, limits: VehicleLimits | None = None, box=GameParams().box, *,
                 model: ScriptedPolicy | Sequence[ScriptedPolicy] | None = None,
                 combine: str = "max", steps: int = 3, radius: float = 15.0, **intercept):
        super().__init__(limits, box, **intercept)
        if steps < 1 or not radius > 0:
            raise ValueError(f"LookaheadHunters: steps={steps} must be >= 1 and radius={radius}"
                             " > 0")
        if combine not in ("max", "mean"):
            raise ValueError(f"LookaheadHunters: combine={combine!r}: max (the worst case over "
                             "the models) or mean")
        models = [EvasiveEvader(box=box)] if model is None else (
            list(model) if isinstance(model, Sequence) else [model])
        self.models = nn.ModuleList(models)
        self.combine, self.steps, self.radius = combine, int(steps), float(radius)
        self.register_buffer("candidates", torch.tensor(
            list(itertools.product((-1.0, 0.0, 1.0), repeat=3))), persistent=False)

    @classmethod
    def from_env(cls, env, **kwargs) -> LookaheadHunters:
        """With the env's limits and box, planning against the evasive evader of ``env``
        (``model``: other evaders to plan against, e.g. ``[EvasiveEvader.from_env(env),
        StraightToTargetEvader.from_env(env)]``, and ``combine`` how)."""
        kwargs.setdefault("model", EvasiveEvader.from_env(env))
        return super().from_env(env, **kwargs)

    def act(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        base = super().act(hunters, evader)  # [..., n_h, 3]
        dist = torch.linalg.vector_norm(evader[..., :3] - hunters[..., :3], dim=-1)
        near = dist < self.radius  # [..., n_h]
        if not bool(near.any()):
            return base
        box = self.box.tolist()
        cand = self.candidates.to(base)
        c, n_h = cand.shape[0], hunters.shape[-2]
        lead = hunters.shape[:-2]
        out = base.clone()
        for i in range(n_h):
            if not bool(near[..., i].any()):
                continue
            # hunter i tries each candidate while the others hold their intercept actions
            a_h = base.unsqueeze(-3).expand(*lead, c, n_h, 3).clone()
            a_h[..., i, :] = cand
            nearest = torch.stack([self._nearest(hunters, evader, a_h, i, m, box)
                                   for m in self.models], -1)  # [..., c, models]
            score = nearest.amax(-1) if self.combine == "max" else nearest.mean(-1)
            pick = cand[score.argmin(-1)]  # [..., 3]
            out[..., i, :] = torch.where(near[..., i, None], pick, base[..., i, :])
        return out

    def _nearest(self, hunters, evader, a_h, i: int, model, box) -> torch.Tensor:
        """``[..., c]`` how close hunter ``i`` comes to the evader in ``steps`` steps of each
        candidate (``a_h`` ``[..., c, n_h, 3]``, held) with ``model`` playing the evader."""
        c = a_h.shape[-3]
        h = hunters.unsqueeze(-3).expand(*hunters.shape[:-2], c, *hunters.shape[-2:])
        e = evader.unsqueeze(-3).expand(*evader.shape[:-2], c, *evader.shape[-2:])
        nearest = torch.full(h.shape[:-2], math.inf, dtype=a_h.dtype, device=a_h.device)
        for t in range(self.steps):
            a_e = model.act(h, e)
            h2 = step_vehicles(h, a_h, self.limits, box)
            e2 = step_vehicles(e, a_e, model.limits, box)
            d = closest_approach(*(x[..., j, :3].movedim(-1, 0)
                                   for x, j in ((h, i), (h2, i), (e, 0), (e2, 0))))
            nearest = torch.minimum(nearest, d + 0.01 * t)  # sooner breaks a tie
            h, e = h2, e2
        return nearest
