"""Pure tensor physics of the hunting game: no TorchRL, no state, no Python loop.

Layout: **component first, batch last**. A vehicle state is ``eta[7, *shape]``
(paper eq. 22: ``x, y, z, psi, u, w, r`` in metres, radians, m/s, rad/s), a
position ``p[3, *shape]``. Inside the env ``shape`` is ``[n_agents, num_envs]``,
so every component is one contiguous block with the games innermost: elementwise
and pairwise operations then run over long contiguous rows, which on a CPU is
several times faster than a ``[num_envs, n_agents, 7]`` layout whose innermost
dimension has 3 or 7 entries. The TorchRL wrapper transposes once at the edge.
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
    v_max: torch.Tensor | float,
    w_max: float,
    action_scale: tuple[float, float, float],
    dt: float,
    box: tuple[float, float, float],
) -> torch.Tensor:
    """Advance every vehicle by one step (paper eq. 20-21, docs/game.md#vehicles).

    Args:
        eta: ``[7, *shape]`` current states.
        action: ``[3, *shape]`` actions ``(du, dw, dpsi)`` in ``[-1, 1]`` (clipped here).
        v_max: maximum total speed (m/s), a float or a tensor broadcastable to ``shape``.
        w_max: maximum vertical speed, m/s.
        action_scale: per-step increments ``(du_max, dw_max, dpsi_max)`` for a unit action.
        dt: time step, s.
        box: ``(X, Y, Z)`` extent of the box ``[0, X] x [0, Y] x [0, Z]``; positions
            are clamped to it (the walls are hard, speeds are kept).

    Returns:
        ``[7, *shape]`` next states.
    """
    a = action.clamp(-1.0, 1.0)
    du = a[0] * action_scale[0]
    dw = a[1] * action_scale[1]
    dpsi = a[2] * action_scale[2]
    psi = wrap_angle(eta[PSI] + dpsi)
    r = dpsi / dt
    u = torch.minimum(torch.clamp_min(eta[U] + du, 0.0), torch.as_tensor(v_max, dtype=eta.dtype,
                                                                         device=eta.device))
    w = (eta[W] + dw).clamp(-w_max, w_max)
    # total speed limit: scale (u, w) back onto the v_max sphere (docs/game.md#vehicles)
    speed = torch.sqrt(u * u + w * w)
    shrink = torch.clamp_max(v_max / speed.clamp_min(1e-12), 1.0)
    u = u * shrink
    w = w * shrink
    # eq. (20): x' = u cos psi, y' = u sin psi, z' = w
    x = (eta[X] + u * torch.cos(psi) * dt).clamp(0.0, box[0])
    y = (eta[Y] + u * torch.sin(psi) * dt).clamp(0.0, box[1])
    z = (eta[Z] + w * dt).clamp(0.0, box[2])
    return torch.stack((x, y, z, psi, u, w, r))


def closest_approach(
    a0: torch.Tensor, a1: torch.Tensor, b0: torch.Tensor, b1: torch.Tensor
) -> torch.Tensor:
    """Minimum distance between two points moving linearly over one step.

    ``a`` moves from ``a0`` to ``a1`` and ``b`` from ``b0`` to ``b1`` in the same
    interval ``t in [0, 1]``; returns ``min_t |(a0 - b0) + t ((a1 - b1) - (a0 - b0))|``.
    Inputs ``[3, *shape]`` (broadcastable); output ``[*shape]``.
    """
    d0 = a0 - b0
    return closest_distance(d0, (a1 - b1) - d0, 1.0)


def closest_distance(d0: torch.Tensor, dv: torch.Tensor, t_max: float) -> torch.Tensor:
    """``min |d0 + t dv|`` over ``t in [0, t_max]``: the closest a relative position ``d0``
    moving at ``dv`` comes to 0. Inputs ``[3, *shape]``; output ``[*shape]``."""
    vv = (dv * dv).sum(0)
    t = (-(d0 * dv).sum(0) / vv.clamp_min(1e-12)).clamp(0.0, t_max)
    closest = d0 + t * dv
    return torch.sqrt((closest * closest).sum(0))


def world_velocity(eta: torch.Tensor) -> torch.Tensor:
    """``[7, *shape] -> [3, *shape]``: each vehicle's velocity ``(u cos psi, u sin psi, w)``."""
    return torch.stack((eta[U] * torch.cos(eta[PSI]), eta[U] * torch.sin(eta[PSI]), eta[W]))


def distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Euclidean distance of ``[3, *shape]`` points (broadcastable)."""
    d = a - b
    return torch.sqrt((d * d).sum(0))


def relative_coordinates(p_from: torch.Tensor, p_to: torch.Tensor) -> torch.Tensor:
    """The paper's C^ij = (phi, d_p, d_z) (eq. 23) of the vector ``p_from -> p_to``.

    Inputs ``[3, *shape]`` (broadcastable); output ``[3, *shape]``: phi the angle of
    the XOY projection against +X (radians), d_p its length, d_z the vertical part.
    """
    d = p_to - p_from
    phi = torch.atan2(d[1], d[0])
    d_p = torch.sqrt(d[0] * d[0] + d[1] * d[1])
    return torch.stack((phi, d_p, d[2]))


def heading_towards(p_from: torch.Tensor, p_to: torch.Tensor) -> torch.Tensor:
    """Heading psi (radians, against +X in the XOY plane) that faces ``p_to``."""
    d = p_to - p_from
    return torch.atan2(d[1], d[0])
