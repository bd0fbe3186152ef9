"""Scripted (hand-written) policies for the hunting game, usable as TorchRL policies.

Every policy reads the physical states ``("hunters", "eta")`` ``[..., n_h, 7]`` and
``("evader", "eta")`` ``[..., 1, 7]`` (eta = x, y, z, psi, u, w, r, docs/game.md#vehicles) from the
tensordict and writes its own group's ``(group, "action")`` in ``[-1, 1]^3``.
Everything is batched over games and agents (no Python loop), so the policies
run inside ``env.rollout(max_steps, policy)`` and ``torchrl.collectors.Collector``.

All of them share one piece, :func:`steer`: turn a desired 3-D direction and
speed into the per-step increments ``(du, dw, dpsi)`` allowed by the vehicle
model (paper eq. 20-22), see :class:`VehicleLimits`.

Walls: the box's walls are hard (positions are clamped, docs/game.md#vehicles). The policies
account for it by clamping predicted aim points into the box, by ignoring the
part of the evader's estimated velocity that pushes into a wall it touches
(that part does not move it), and, for the potential-field evader, by dropping
the component of the flight from the hunters that points into a nearby wall,
so it slides along the wall instead of pinning itself against it.

Hunters keep apart: two hunters closer than 1 m end the game in a collision,
and hunters heading for the same evader converge on each other; both hunter
policies therefore add a short-range separation push that looks a couple of
seconds ahead (see :class:`HunterPolicy`). Without it, pure intercept
in scenarios B and C ends in a hunter collision in most games.

Policies:

* :class:`StraightToTargetEvader` -- full speed straight at the escape target T.
* :class:`PotentialFieldEvader` -- attraction to T plus repulsion from hunters
  within a radius, stronger for closer hunters.
* :class:`PurePursuitHunters` -- every hunter heads at the evader's current position.
* :class:`InterceptHunters` -- every hunter heads at the point where it can meet
  the evader if the evader keeps its current velocity (pure pursuit when no
  such point exists).
* :class:`~rcmac.policies.lookahead.LookaheadHunters` -- near the evader, the action whose
  next few steps against the evasive evader's rule come closest to it; the intercept
  farther away.
* :class:`JointPolicy` -- one policy per group combined into one env policy;
  :func:`make_scripted_policy` builds one by name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn

from rcmac.envs.params import GameParams
from rcmac.envs.physics import PSI
from rcmac.envs.shield import separation_push
from rcmac.envs.steering import (  # noqa: F401  (re-exported: rcmac.policies.scripted.steer ...)
    VehicleLimits,
    direction_command,
    steer,
    steer_towards,
    velocity_of,
)

HUNTERS_ETA = ("hunters", "eta")
EVADER_ETA = ("evader", "eta")
_EPS = 1e-9


# ---------------------------------------------------------------- steering
# VehicleLimits, velocity_of, direction_command, steer, steer_towards: rcmac.envs.steering


# ----------------------------------------------------------- wall helpers
def clamp_to_box(p: torch.Tensor, box: torch.Tensor) -> torch.Tensor:
    """Clamp points ``[..., 3]`` into ``[0, box]``."""
    return torch.maximum(torch.minimum(p, box), torch.zeros_like(box))


def drop_into_wall(
    vec: torch.Tensor, pos: torch.Tensor, box: torch.Tensor, margin: float
) -> torch.Tensor:
    """Zero the components of ``vec`` that point into a wall within ``margin`` of ``pos``.

    Moving into a hard wall does nothing (positions are clamped), so the part of
    a desired motion or of an estimated velocity that points into a wall the
    vehicle touches (``margin`` m, ``0`` = exactly on it) is dropped.
    """
    at_low = (pos <= margin) & (vec < 0)
    at_high = (pos >= box - margin) & (vec > 0)
    return torch.where(at_low | at_high, torch.zeros_like(vec), vec)


def intercept_time(
    rel_pos: torch.Tensor, target_vel: torch.Tensor, speed: float | torch.Tensor
) -> torch.Tensor:
    """Earliest ``t > 0`` with ``|rel_pos + target_vel t| = speed t``; ``inf`` if none.

    ``rel_pos`` is target minus pursuer ``[..., 3]``, ``target_vel`` the target's
    constant velocity ``[..., 3]``, ``speed`` the pursuer's speed. Solves
    ``(v.v - s^2) t^2 + 2 (r.v) t + r.r = 0`` for its smallest positive root.
    """
    s2 = torch.as_tensor(speed, dtype=rel_pos.dtype, device=rel_pos.device) ** 2
    a = (target_vel * target_vel).sum(-1) - s2
    b = 2.0 * (rel_pos * target_vel).sum(-1)
    c = (rel_pos * rel_pos).sum(-1)
    inf = torch.full_like(c, math.inf)
    disc = b * b - 4.0 * a * c
    sq = torch.sqrt(torch.clamp_min(disc, 0.0))
    quadratic = a.abs() > 1e-9
    a_safe = torch.where(quadratic, a, torch.ones_like(a))
    r1 = (-b - sq) / (2.0 * a_safe)
    r2 = (-b + sq) / (2.0 * a_safe)
    r1 = torch.where(r1 > 0, r1, inf)
    r2 = torch.where(r2 > 0, r2, inf)
    t_quad = torch.where(disc >= 0, torch.minimum(r1, r2), inf)
    # equal speeds: the equation is linear, 2 (r.v) t + r.r = 0
    t_lin = torch.where(b < 0, -c / torch.where(b < 0, b, -torch.ones_like(b)), inf)
    t = torch.where(quadratic, t_quad, t_lin)
    return torch.where(c <= 1e-12, torch.zeros_like(c), t)


# --------------------------------------------------------------- policies
class ScriptedPolicy(TensorDictModuleBase):
    """Base of the scripted policies: reads both groups' eta, writes one group's action.

    Subclasses implement :meth:`act` on plain tensors. The module has no
    parameters; it works on any leading batch shape.

    Args:
        limits: the controlled group's :class:`VehicleLimits`.
        box: extent of the box (m), the box is ``[0, box]``.
    """

    group: str = ""

    def __init__(self, limits: VehicleLimits, box=GameParams().box):
        super().__init__()
        self.limits = limits
        self.register_buffer("box", torch.as_tensor(box, dtype=torch.get_default_dtype()),
                             persistent=False)
        self.in_keys = [HUNTERS_ETA, EVADER_ETA]
        self.out_keys = [(self.group, "action")]

    @classmethod
    def from_env(cls, env, **kwargs) -> ScriptedPolicy:
        """Build the policy with the limits, box (and target) of an ``AUVHuntEnv``."""
        kwargs.setdefault("limits", VehicleLimits.from_env(env, cls.group))
        kwargs.setdefault("box", env.game.box)
        if cls.group == "evader":
            kwargs.setdefault("target", env.game.target)
        return cls(**kwargs)

    def act(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        """``[..., n_h, 7]``, ``[..., 1, 7]`` -> this group's action ``[..., n, 3]``."""
        raise NotImplementedError

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        hunters = tensordict.get(HUNTERS_ETA)
        evader = tensordict.get(EVADER_ETA)
        action = self.act(hunters, evader)
        tensordict.set((self.group, "action"), action.to(hunters.dtype))
        return tensordict


class EvaderPolicy(ScriptedPolicy):
    """Base of the scripted evaders: the evader's limits, the box and the target T."""

    group = "evader"

    def __init__(self, limits: VehicleLimits | None = None, box=GameParams().box,
                 target=GameParams().target):
        super().__init__(limits or VehicleLimits(v_max=2.5), box)
        self.register_buffer("target", torch.as_tensor(target, dtype=torch.get_default_dtype()),
                             persistent=False)

    def _to_target(self, evader: torch.Tensor) -> torch.Tensor:
        return self.target.to(evader) - evader[..., :3]


class StraightToTargetEvader(EvaderPolicy):
    """The evader flies at full speed straight at the escape target T.

    It turns towards T's bearing and climbs or dives towards T's depth,
    ignoring the hunters (the scripted evader of docs/algorithm.md#competitive-training).

    Args:
        limits: the evader's :class:`VehicleLimits` (default v_max = 2.5 m/s).
        box: extent of the box (m).
        target: the escape target T (m).
    """

    def act(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        to_t = self._to_target(evader)
        return steer_towards(evader, to_t, self.limits, depth_gap=to_t[..., 2])


class PotentialFieldEvader(EvaderPolicy):
    """The evader follows an artificial potential field: T attracts, hunters repel.

    Desired direction (then flown at full speed)::

        d = attraction * unit(T - p) + repulsion * sum_i max(0, radius / d_i - 1) * unit(p - h_i)

    so a hunter at ``radius / 2`` pushes as hard as T pulls and a closer one
    harder (the push grows like ``1 / d_i``); hunters beyond ``radius`` are
    ignored. The part of the push that points into a wall within ``wall_margin``
    is dropped (the evader slides along the wall instead). Where the two forces
    cancel, the evader goes straight at T.

    Args:
        limits, box, target: as :class:`StraightToTargetEvader`.
        attraction: gain of the pull towards T.
        repulsion: gain of the push away from the hunters.
        radius: hunters farther than this (m) do not push.
        wall_margin: distance (m) from a wall within which pushes into it are dropped.
    """

    def __init__(self, limits: VehicleLimits | None = None, box=GameParams().box,
                 target=GameParams().target, *, attraction: float = 1.0,
                 repulsion: float = 1.0, radius: float = 60.0, wall_margin: float = 5.0):
        super().__init__(limits, box, target)
        if radius <= 0:
            raise ValueError(f"PotentialFieldEvader: radius={radius} must be > 0")
        self.attraction = float(attraction)
        self.repulsion = float(repulsion)
        self.radius = float(radius)
        self.wall_margin = float(wall_margin)

    def act(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        p = evader[..., :3]  # [..., 1, 3]
        to_t = self._to_target(evader)
        pull = to_t / torch.linalg.vector_norm(to_t, dim=-1, keepdim=True).clamp_min(_EPS)
        away = p - hunters[..., :3]  # [..., n_h, 3]
        dist = torch.linalg.vector_norm(away, dim=-1, keepdim=True).clamp_min(_EPS)
        weight = torch.clamp_min(self.radius / dist - 1.0, 0.0)
        push = (weight * away / dist).sum(-2, keepdim=True)
        push = drop_into_wall(push, p, self.box.to(p), self.wall_margin)
        d = self.attraction * pull + self.repulsion * push
        cancelled = torch.linalg.vector_norm(d, dim=-1, keepdim=True) < 1e-6
        d = torch.where(cancelled, pull, d)
        return steer_towards(evader, d, self.limits)


class EvasiveEvader(PotentialFieldEvader):
    """The potential-field evader with a break turn: when the nearest hunter is within
    ``break_radius`` and closing, it turns across the hunter's line of approach instead of
    running straight away from it.

    A faster pursuer cannot be outrun, but it cannot turn tighter than its speed allows
    (turn radius ``v / (dpsi_max / dt)``, about 5 m at 2.7 m/s): a sideways break close to
    contact makes it overshoot and come round again. The break direction is the component
    of ``p - h`` perpendicular to the hunter's velocity (the side the evader is already on),
    with a vertical share away from the hunter; far from every hunter it flies the
    potential field (T attracts, hunters repel).

    Args:
        limits, box, target, attraction, repulsion, radius, wall_margin: as
            :class:`PotentialFieldEvader`.
        break_radius: the nearest hunter closer than this (m) triggers the break turn.
    """

    def __init__(self, limits: VehicleLimits | None = None, box=GameParams().box,
                 target=GameParams().target, *, break_radius: float = 25.0, **kwargs):
        super().__init__(limits, box, target, **kwargs)
        if break_radius <= 0:
            raise ValueError(f"EvasiveEvader: break_radius={break_radius} must be > 0")
        self.break_radius = float(break_radius)

    def act(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        cruise = super().act(hunters, evader)
        p = evader[..., :3]  # [..., 1, 3]
        away = p - hunters[..., :3]  # [..., n_h, 3]
        dist = torch.linalg.vector_norm(away, dim=-1)  # [..., n_h]
        k = dist.argmin(-1, keepdim=True)  # the nearest hunter
        near_away = away.gather(-2, k.unsqueeze(-1).expand(*k.shape, 3))  # [..., 1, 3]
        near_d = dist.gather(-1, k).unsqueeze(-1)  # [..., 1, 1]
        v_h = velocity_of(hunters).gather(-2, k.unsqueeze(-1).expand(*k.shape, 3))
        closing = (v_h * near_away).sum(-1, keepdim=True) > 0  # the hunter flies at it
        v_dir = v_h / torch.linalg.vector_norm(v_h, dim=-1, keepdim=True).clamp_min(_EPS)
        side = near_away - (near_away * v_dir).sum(-1, keepdim=True) * v_dir
        side_n = torch.linalg.vector_norm(side, dim=-1, keepdim=True)
        # exactly on the line of approach: break to the evader's left
        psi = evader[..., PSI]
        left = torch.stack((-torch.sin(psi), torch.cos(psi), torch.zeros_like(psi)), -1)
        side = torch.where(side_n > 1e-3, side / side_n.clamp_min(_EPS), left)
        side = side + 0.5 * torch.sign(near_away[..., 2:3]) * torch.tensor(
            [0.0, 0.0, 1.0], dtype=p.dtype, device=p.device)
        side = drop_into_wall(side, p, self.box.to(p), self.wall_margin)
        evade = steer_towards(evader, side, self.limits)
        breaking = closing & (near_d < self.break_radius)
        return torch.where(breaking, evade, cruise)


class HunterPolicy(ScriptedPolicy):
    """Hunters that head for aim points while keeping apart from each other.

    Two hunters closer than ``collision_radius`` (1 m) end the game (docs/game.md#outcomes),
    and hunters aiming at the same evader converge on each other. So each
    hunter's unit direction to its aim point gets a separation push from every
    other hunter j: with ``m_ij`` the separation vector of the pair at its
    closest approach within the next ``lookahead`` seconds (at the current
    velocities; ``lookahead=0`` uses the current separation), the push is
    ``separation_gain * max(0, separation / |m_ij| - 1) * unit(m_ij)``: as
    strong as the pull at ``|m_ij| = separation / 2``, stronger closer, nothing
    beyond ``separation``. Looking ahead is what avoids crossing collisions: at
    2.6 m/s and 30 degrees of turn per step, a push from the current distance
    alone comes too late. ``separation=0`` turns the push off.
    """

    group = "hunters"

    def __init__(self, limits: VehicleLimits | None = None, box=GameParams().box, *,
                 separation: float = 4.0, separation_gain: float = 1.0,
                 lookahead: float = 2.0):
        super().__init__(limits or VehicleLimits(v_max=2.6), box)
        if separation < 0 or lookahead < 0:
            raise ValueError(f"{type(self).__name__}: separation={separation} and "
                             f"lookahead={lookahead} must be >= 0")
        self.separation = float(separation)
        self.separation_gain = float(separation_gain)
        self.lookahead = float(lookahead)

    def aim_points(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        """``[..., n_h, 3]`` the point each hunter heads for."""
        raise NotImplementedError

    def separation_push(self, hunters: torch.Tensor) -> torch.Tensor:
        """``[..., n_h, 3]`` the push away from the hunters within ``separation``."""
        vel = velocity_of(hunters) if self.lookahead > 0 else None
        return separation_push(hunters[..., :3], vel, self.separation, self.lookahead)

    def act(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        to_aim = self.aim_points(hunters, evader) - hunters[..., :3]
        d = to_aim
        if self.separation > 0 and hunters.shape[-2] > 1:
            pull = to_aim / torch.linalg.vector_norm(to_aim, dim=-1, keepdim=True).clamp_min(_EPS)
            d = pull + self.separation_gain * self.separation_push(hunters)
        return steer_towards(hunters, d, self.limits)


class PurePursuitHunters(HunterPolicy):
    """Every hunter flies at full speed straight at the evader's current position.

    Args:
        limits: the hunters' :class:`VehicleLimits` (default v_max = 2.6 m/s).
        box: extent of the box (m).
        separation: radius (m) of the push that keeps hunters apart (0 = off).
        separation_gain: its strength relative to the pull towards the aim point.
        lookahead: how far ahead (s) the push looks for the pair's closest approach.
    """

    def aim_points(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        return evader[..., :3].expand_as(hunters[..., :3])


class InterceptHunters(HunterPolicy):
    """Every hunter leads the evader: it aims where it can meet it (intercept guidance).

    The evader's velocity is estimated from its eta, ``(u cos psi, u sin psi, w)``
    (the part pushing into a wall it touches is dropped, the wall stops it).
    Each hunter solves ``|r + v t| = v_max t`` for the earliest intercept time
    ``t`` (:func:`intercept_time`), capped at ``horizon`` seconds, and heads at the
    predicted point ``p_e + v t`` clamped into the box. Without a solution (the
    evader outruns it) it falls back to pure pursuit.

    Terminal phase: within ``terminal_radius`` of the evader the lead time is
    capped at ``|r| / v_max``, so the aim point is at most ``|r| |v| / v_max``
    ahead of the evader and closes in on it as the hunter does. Without this, a
    hunter a few metres behind a turning evader aims tens of metres ahead
    (``t = |r| / (v_max - |v|)`` in a tail chase) and flies beside it in a
    parallel lane instead of touching it.

    Args:
        limits: the hunters' :class:`VehicleLimits` (default v_max = 2.6 m/s).
        box: extent of the box (m).
        horizon: longest lead time (s); ``inf`` for no cap.
        terminal_radius: within this distance (m) of the evader the lead time is
            capped at the time to reach the evader's current position.
        separation, separation_gain, lookahead: keeping apart, as in
            :class:`PurePursuitHunters`.
    """

    def __init__(self, limits: VehicleLimits | None = None, box=GameParams().box, *,
                 horizon: float = math.inf, terminal_radius: float = 40.0, **separation):
        super().__init__(limits, box, **separation)
        if not horizon > 0 or not terminal_radius >= 0:
            raise ValueError(f"InterceptHunters: horizon={horizon} must be > 0 and "
                             f"terminal_radius={terminal_radius} >= 0")
        self.horizon = float(horizon)
        self.terminal_radius = float(terminal_radius)

    def aim_points(self, hunters: torch.Tensor, evader: torch.Tensor) -> torch.Tensor:
        """``[..., n_h, 3]`` the point each hunter heads for."""
        p_e = evader[..., :3]
        box = self.box.to(p_e)
        v_e = drop_into_wall(velocity_of(evader), p_e, box, 0.0)
        rel = p_e - hunters[..., :3]
        t = intercept_time(rel, v_e, self.limits.v_max)
        t = torch.where(torch.isfinite(t), t.clamp(max=self.horizon), torch.zeros_like(t))
        dist = torch.linalg.vector_norm(rel, dim=-1)
        reach = dist / self.limits.v_max  # time to the evader's current position
        t = torch.where(dist < self.terminal_radius, torch.minimum(t, reach), t)
        return clamp_to_box(p_e + v_e * t.unsqueeze(-1), box)



# ------------------------------------------------------------ combination
class JointPolicy(TensorDictModuleBase):
    """One policy per group, combined into one policy for the whole env.

    ``JointPolicy({"hunters": p_h, "evader": p_e})`` calls each group's policy on
    the same tensordict; each writes its ``(group, "action")``. Any
    ``TensorDictModuleBase`` works as a member (scripted or learned).
    """

    def __init__(self, policies: Mapping[str, TensorDictModuleBase]):
        super().__init__()
        if not policies:
            raise ValueError("JointPolicy needs at least one group's policy")
        self.policies = nn.ModuleDict(dict(policies))
        in_keys, out_keys = [], []
        for group, policy in self.policies.items():
            action_key = (group, "action")
            if action_key not in [tuple(k) if isinstance(k, tuple) else k
                                  for k in policy.out_keys]:
                raise ValueError(f"JointPolicy: the policy for {group!r} does not write "
                                 f"{action_key}; its out_keys are {policy.out_keys}")
            in_keys += [k for k in policy.in_keys if k not in in_keys]
            out_keys += [k for k in policy.out_keys if k not in out_keys]
        self.in_keys = in_keys
        self.out_keys = out_keys

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for policy in self.policies.values():
            tensordict = policy(tensordict)
        return tensordict

