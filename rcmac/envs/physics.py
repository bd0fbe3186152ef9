"""Pure tensor physics of the hunting game: no TorchRL, no state, no Python loop.

Every function works on leading batch dimensions ``[..., n_agents, ...]`` and is
differentiable where it makes sense. The TorchRL wrapper in
:mod:`rcmac.envs.auv_hunt` only calls into these.

The vehicle state ``eta`` follows the paper's eq. (22):
``eta = [x, y, z, psi, u, w, r]`` (metres, radians, m/s, rad/s).
"""

from __future__ import annotations

import math

import torch

X, Y, Z, PSI, U, W, R = range(7)
ETA_DIM = 7


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap an angle to (-pi, pi]."""
    wrapped = torch.remainder(angle + math.pi, 2 * math.pi) - math.pi
    # remainder maps +pi to -pi; the interval is half-open on the left.
    return torch.where(wrapped <= -math.pi, wrapped + 2 * math.pi, wrapped)


def kinematics_step(
    eta: torch.Tensor,
    action: torch.Tensor,
    *,
    v_max: torch.Tensor,
    w_max: float,
    action_scale: torch.Tensor,
    dt: float,
    box_low: torch.Tensor,
    box_high: torch.Tensor,
) -> torch.Tensor:
    """Advance every vehicle by one step (paper eq. 20-21, SPEC 2.3).

    Args:
        eta: ``[..., n, 7]`` current states.
        action: ``[..., n, 3]`` actions ``(du, dw, dpsi)`` in ``[-1, 1]`` (clipped here).
        v_max: ``[n]`` (or broadcastable) maximum total speed per vehicle, m/s.
        w_max: maximum vertical speed, m/s.
        action_scale: ``[3]`` per-step increments ``(du_max, dw_max, dpsi_max)``.
        dt: time step, s.
        box_low, box_high: ``[3]`` corners of the box; positions are clamped to it.

    Returns:
        ``[..., n, 7]`` next states.
    """
    a = action.clamp(-1.0, 1.0) * action_scale
    du, dw, dpsi = a.unbind(-1)
    psi = wrap_angle(eta[..., PSI] + dpsi)
    r = dpsi / dt
    u = torch.minimum(torch.clamp_min(eta[..., U] + du, 0.0), v_max)
    w = (eta[..., W] + dw).clamp(-w_max, w_max)
    # total speed limit: scale (u, w) back onto the v_max sphere (SPEC 2.3)
    speed = torch.sqrt(u * u + w * w)
    shrink = torch.where(speed > v_max, v_max / speed.clamp_min(1e-12), torch.ones_like(speed))
    u = u * shrink
    w = w * shrink
    # eq. (20): x' = u cos psi, y' = u sin psi, z' = w
    pos = eta[..., X:PSI] + torch.stack((u * torch.cos(psi), u * torch.sin(psi), w), dim=-1) * dt
    pos = torch.maximum(torch.minimum(pos, box_high), box_low)
    return torch.cat((pos, torch.stack((psi, u, w, r), dim=-1)), dim=-1)


def closest_approach(
    a0: torch.Tensor, a1: torch.Tensor, b0: torch.Tensor, b1: torch.Tensor
) -> torch.Tensor:
    """Minimum distance between two points moving linearly over one step.

    ``a`` moves from ``a0`` to ``a1`` and ``b`` from ``b0`` to ``b1`` in the same
    interval ``t in [0, 1]``; returns ``min_t |(a0 - b0) + t ((a1 - b1) - (a0 - b0))|``.
    All inputs ``[..., 3]`` (broadcastable); output ``[...]``.
    """
    d0 = a0 - b0
    dv = (a1 - b1) - d0
    vv = (dv * dv).sum(-1)
    t = torch.where(vv > 1e-12, -(d0 * dv).sum(-1) / vv.clamp_min(1e-12), torch.zeros_like(vv))
    t = t.clamp(0.0, 1.0)
    closest = d0 + t.unsqueeze(-1) * dv
    return torch.linalg.vector_norm(closest, dim=-1)


def relative_coordinates(p_from: torch.Tensor, p_to: torch.Tensor) -> torch.Tensor:
    """The paper's C^ij = (phi, d_p, d_z) (eq. 23) of the vector ``p_from -> p_to``.

    Inputs ``[..., 3]`` (broadcastable); output ``[..., 3]``: phi the angle of the
    XOY projection against +X (radians), d_p its length, d_z the vertical component.
    """
    d = p_to - p_from
    phi = torch.atan2(d[..., 1], d[..., 0])
    d_p = torch.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    return torch.stack((phi, d_p, d[..., 2]), dim=-1)


def pairwise_distances(p: torch.Tensor) -> torch.Tensor:
    """``[..., n, 3] -> [..., n, n]`` Euclidean distances."""
    diff = p.unsqueeze(-2) - p.unsqueeze(-3)
    return torch.linalg.vector_norm(diff, dim=-1)


def pairwise_closest_approach(p0: torch.Tensor, p1: torch.Tensor) -> torch.Tensor:
    """``[..., n, 3] x 2 -> [..., n, n]`` closest approach of every pair during a step."""
    return closest_approach(
        p0.unsqueeze(-2), p1.unsqueeze(-2), p0.unsqueeze(-3), p1.unsqueeze(-3)
    )


def heading_towards(p_from: torch.Tensor, p_to: torch.Tensor) -> torch.Tensor:
    """Heading psi (radians, against +X in the XOY plane) that faces ``p_to``."""
    d = p_to - p_from
    return torch.atan2(d[..., 1], d[..., 0])
