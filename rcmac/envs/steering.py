"""Steering of the game's vehicles: a desired direction and speed -> an action.

Pure tensor functions in the ``[..., 7]`` layout of the TensorDicts (eta = x, y, z, psi, u, w,
r, docs/game.md#vehicles): what one step of the vehicle model (paper eq. 20-22) allows, shared
by the scripted policies (:mod:`rcmac.policies.scripted`) and the hunters' separation shield
(:mod:`rcmac.envs.shield`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from rcmac.envs.params import GameParams
from rcmac.envs.physics import PSI, U, W, kinematics_step, wrap_angle

_EPS = 1e-9


@dataclass(frozen=True)
class VehicleLimits:
    """What one vehicle can do per step (docs/game.md#vehicles); defaults are the paper's.

    Attributes:
        v_max: top total speed sqrt(u^2 + w^2) (m/s).
        w_max: top vertical speed (m/s).
        du_max, dw_max, dpsi_max: the increments of one unit of action per step.
        dt: time step (s).
    """

    v_max: float
    w_max: float = 1.0
    du_max: float = 0.5
    dw_max: float = 0.3
    dpsi_max: float = math.pi / 6
    dt: float = 1.0

    @classmethod
    def from_game(cls, game: GameParams, v_max: float) -> VehicleLimits:
        return cls(v_max=float(v_max), w_max=game.w_max, du_max=game.du_max,
                   dw_max=game.dw_max, dpsi_max=game.dpsi_max, dt=game.dt)

    @classmethod
    def from_env(cls, env, group: str) -> VehicleLimits:
        """The limits of ``group`` (``"hunters"`` or ``"evader"``) in an ``AUVHuntEnv``."""
        scen = env.scenario
        v_max = {"hunters": scen.hunter_v_max, "evader": scen.evader_v_max}[group]
        return cls.from_game(env.game, v_max)


def step_vehicles(eta: torch.Tensor, action: torch.Tensor, limits: VehicleLimits,
                  box=(math.inf, math.inf, math.inf)) -> torch.Tensor:
    """One step of the vehicle model (paper eq. 20-21, :func:`rcmac.envs.physics.kinematics_step`)
    in the ``[..., 7]`` layout: ``eta`` ``[..., 7]`` and ``action`` ``[..., 3]`` -> the next
    ``[..., 7]``, within ``limits``; positions clamped to ``box`` (unbounded by default)."""
    return kinematics_step(
        eta.movedim(-1, 0), action.movedim(-1, 0).to(eta.dtype), v_max=limits.v_max,
        w_max=limits.w_max, action_scale=(limits.du_max, limits.dw_max, limits.dpsi_max),
        dt=limits.dt, box=tuple(float(b) for b in box),
    ).movedim(0, -1)


def velocity_of(eta: torch.Tensor) -> torch.Tensor:
    """``[..., 7] -> [..., 3]`` world-frame velocity (u cos psi, u sin psi, w), eq. (20)."""
    u, psi = eta[..., U], eta[..., PSI]
    return torch.stack((u * torch.cos(psi), u * torch.sin(psi), eta[..., W]), dim=-1)


def direction_command(
    direction: torch.Tensor,
    speed: float | torch.Tensor,
    limits: VehicleLimits,
    depth_gap: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Desired heading, forward and vertical speed to travel along ``direction``.

    ``direction`` ``[..., 3]`` need not be normalised. The vertical speed is the
    direction's vertical share of ``speed``, capped by ``w_max``; the forward
    speed takes the rest of ``speed`` (total speed = ``speed``). If the depth
    gap to the destination is given (``[...]``, m), the vertical speed is also
    capped at the speed from which the vehicle can still stop within it,
    ``sqrt(2 dw_max |gap| / dt)``, so it does not overshoot in depth.
    Returns ``(psi_des, u_des, w_des)``, each ``[...]``.
    """
    speed = torch.as_tensor(speed, dtype=direction.dtype, device=direction.device)
    speed = torch.clamp(speed, max=limits.v_max)
    dx, dy, dz = direction.unbind(-1)
    norm = torch.linalg.vector_norm(direction, dim=-1).clamp_min(_EPS)
    psi_des = torch.atan2(dy, dx)
    w_cap = torch.full_like(dz, limits.w_max)
    if depth_gap is not None:
        w_cap = torch.minimum(w_cap, torch.sqrt(2.0 * limits.dw_max / limits.dt * depth_gap.abs()))
    w_des = speed * dz / norm
    w_des = torch.maximum(torch.minimum(w_des, w_cap), -w_cap)
    u_des = torch.sqrt(torch.clamp_min(speed * speed - w_des * w_des, 0.0))
    return psi_des, u_des, w_des


def steer(
    eta: torch.Tensor,
    psi_des: torch.Tensor,
    u_des: torch.Tensor,
    w_des: torch.Tensor,
    limits: VehicleLimits,
) -> torch.Tensor:
    """Action ``[..., 3]`` in ``[-1, 1]`` that moves ``(psi, u, w)`` towards the targets.

    Each component goes as far as one step allows: the heading turns by at most
    ``dpsi_max`` the short way round, ``u`` and ``w`` change by at most
    ``du_max`` / ``dw_max``. ``eta`` is ``[..., 7]``; the targets ``[...]``.
    """
    dpsi = wrap_angle(psi_des - eta[..., PSI]) / limits.dpsi_max
    du = (u_des - eta[..., U]) / limits.du_max
    dw = (w_des - eta[..., W]) / limits.dw_max
    return torch.stack((du, dw, dpsi), dim=-1).clamp(-1.0, 1.0)


def steer_towards(
    eta: torch.Tensor,
    direction: torch.Tensor,
    limits: VehicleLimits,
    speed: float | torch.Tensor | None = None,
    depth_gap: torch.Tensor | None = None,
) -> torch.Tensor:
    """Action that flies along ``direction`` ``[..., 3]`` at ``speed`` (default v_max).

    ``depth_gap``: see :func:`direction_command`.
    """
    psi_des, u_des, w_des = direction_command(
        direction, limits.v_max if speed is None else speed, limits, depth_gap
    )
    return steer(eta, psi_des, u_des, w_des, limits)
