"""The hunters' separation shield: an on-board collision-avoidance layer (docs/game.md#shield).

Two hunters closer than the collision radius (1 m) end the game, and a team closing on one
evader converges on itself: in scenarios B and C learned hunters lose most games that way.
With ``env.game.shield_radius`` > 0 the environment passes every hunter's action through
:func:`shield_actions` before the vehicle model moves it, as an AUV's own obstacle avoidance
would: where the action keeps the hunter clear of the others it is left as it is; where the
hunters' intended velocities bring a pair closer than ``shield_radius`` (2 m) within
``shield_lookahead`` seconds, the hunter is steered along its intended direction plus
``shield_gain`` times the separation push of :func:`separation_push` (radius
``shield_push_radius``, 4 m), at its intended speed. The scripted hunters keep a wider berth
with the same push in their own steering (:class:`rcmac.policies.scripted.HunterPolicy`), so
the shield seldom acts on them.

Pure tensor functions in the ``[..., n, 7]`` layout of the TensorDicts.
"""

from __future__ import annotations

import torch

from rcmac.envs.steering import VehicleLimits, steer_towards, step_vehicles, velocity_of

_EPS = 1e-9


def closest_separations(pos: torch.Tensor, vel: torch.Tensor | None,
                        lookahead: float = 0.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Every pair's separation at its closest approach within ``lookahead`` s at velocities
    ``vel`` (the current one when ``lookahead`` is 0 or ``vel`` None): ``m_ij = p_i - p_j``
    ``[..., n, n, 3]`` and its length ``[..., n, n, 1]``, infinite on the diagonal."""
    diff = pos.unsqueeze(-2) - pos.unsqueeze(-3)  # [..., i, j, 3] = p_i - p_j
    if lookahead > 0 and vel is not None:
        dv = vel.unsqueeze(-2) - vel.unsqueeze(-3)
        vv = (dv * dv).sum(-1, keepdim=True).clamp_min(_EPS)
        tau = (-(diff * dv).sum(-1, keepdim=True) / vv).clamp(0.0, lookahead)
        diff = diff + dv * tau
    dist = torch.linalg.vector_norm(diff, dim=-1, keepdim=True)
    n = pos.shape[-2]
    self_pair = torch.eye(n, dtype=torch.bool, device=pos.device).unsqueeze(-1)
    return diff, dist.masked_fill(self_pair, float("inf"))


def _push(diff: torch.Tensor, dist: torch.Tensor, radius: float) -> torch.Tensor:
    weight = torch.clamp_min(radius / dist.clamp_min(_EPS) - 1.0, 0.0)
    return (weight * diff / dist.clamp_min(_EPS)).sum(-2)


def separation_push(pos: torch.Tensor, vel: torch.Tensor | None, radius: float,
                    lookahead: float = 0.0) -> torch.Tensor:
    """``[..., n, 3]`` the push that keeps each of ``n`` vehicles apart from the others.

    With ``m_ij`` the separation of a pair at its closest approach (:func:`closest_separations`),
    vehicle i is pushed by ``sum_j max(0, radius / |m_ij| - 1) * unit(m_ij)``: 1 at
    ``|m_ij| = radius / 2``, stronger closer, nothing beyond ``radius``.
    """
    return _push(*closest_separations(pos, vel, lookahead), radius)


def shield_actions(eta: torch.Tensor, action: torch.Tensor, limits: VehicleLimits, *,
                   radius: float, push_radius: float = 4.0, lookahead: float = 2.0,
                   gain: float = 2.0, right_of_way: torch.Tensor | None = None,
                   ) -> tuple[torch.Tensor, torch.Tensor]:
    """The hunters' actions with the separation shield, and where it acted.

    Args:
        eta: ``[..., n, 7]`` the hunters' states before the step.
        action: ``[..., n, 3]`` their actions ``(du, dw, dpsi)`` in ``[-1, 1]``.
        limits: the hunters' :class:`VehicleLimits`.
        radius: a hunter whose closest approach to another (at the velocities the actions
            lead to, within ``lookahead`` s) is nearer than this (m) is steered; 0 turns the
            shield off.
        push_radius: the radius (m) of the :func:`separation_push` that steers it, from every
            hunter whose closest approach is within it (at least ``radius``).
        lookahead: how far ahead (s) the closest approach is looked for.
        gain: the push's strength against the hunter's own intended direction (unit length).
        right_of_way: ``[..., n]`` bool, or None: hunters that keep their action even where
            the shield would steer them (the one closing on the evader), the others of the
            pair giving way alone.

    Returns:
        ``(action, shielded)``: ``[..., n, 3]`` the actions to execute (unchanged where the
        shield did not act) and ``[..., n]`` bool, the hunters whose action it replaced.
    """
    if radius <= 0 or eta.shape[-2] < 2:
        return action, torch.zeros(action.shape[:-1], dtype=torch.bool, device=action.device)
    intended = step_vehicles(eta, action, limits)
    vel = velocity_of(intended)
    diff, dist = closest_separations(eta[..., :3], vel, lookahead)
    push = _push(diff, dist, max(push_radius, radius))
    shielded = (dist < radius).any(-2).squeeze(-1)
    if right_of_way is not None:
        shielded = shielded & ~right_of_way
    speed = torch.linalg.vector_norm(vel, dim=-1)
    heading = vel / speed.unsqueeze(-1).clamp_min(_EPS)
    steered = steer_towards(eta, heading + gain * push, limits, speed=speed)
    return torch.where(shielded.unsqueeze(-1), steered.to(action.dtype), action), shielded
