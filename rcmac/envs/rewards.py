"""Rewards built from named, configurable terms (paper eq. 24-30, docs/game.md#rewards).

A term is a function of a :class:`RewardContext` returning ``[n_hunters, B]``
for a hunter term or ``[B]`` for an evader term (``B`` games; the geometry is
component-first, games last, see :class:`~rcmac.envs.rules.StepGeometry`).
Terms are registered by name::

    from rcmac.envs.rewards import hunter_term

    @hunter_term("depth_bonus")
    def depth_bonus(ctx):
        return (ctx.geo.hunter_pos[2] > 100).float()   # z of every hunter, [n, B]

and switched on from the config with a weight
(``reward.hunter_terms.depth_bonus=0.1``). A term can also be named by import
path, ``"my_package.my_module:my_term"``, with no registration.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import torch

from rcmac.envs.params import RewardParams
from rcmac.envs.physics import distance
from rcmac.envs.rules import Outcome, StepGeometry, zero_effort_miss


@dataclass
class RewardContext:
    geo: StepGeometry
    outcome: torch.Tensor  # [B] int64, Outcome codes
    params: RewardParams
    hunter_reward: torch.Tensor | None = None  # [n, B], set for evader terms


RewardTerm = Callable[[RewardContext], torch.Tensor]
HUNTER_TERMS: dict[str, RewardTerm] = {}
EVADER_TERMS: dict[str, RewardTerm] = {}
#: the potential-based terms, F = shaping_gamma Phi(s') - Phi(s): they leave the optimal
#: policies as they are only for a learner whose own gamma is shaping_gamma
POTENTIAL_TERMS = {"hunters": ("closing", "intercepting"), "evader": ("escaping",)}


def hunter_term(name: str) -> Callable[[RewardTerm], RewardTerm]:
    """Register a hunter reward term under ``name``."""

    def register(fn: RewardTerm) -> RewardTerm:
        HUNTER_TERMS[name] = fn
        return fn

    return register


def evader_term(name: str) -> Callable[[RewardTerm], RewardTerm]:
    """Register an evader reward term under ``name``."""

    def register(fn: RewardTerm) -> RewardTerm:
        EVADER_TERMS[name] = fn
        return fn

    return register


def resolve_term(name: str, registry: dict[str, RewardTerm], group: str) -> RewardTerm:
    """Find a term by registered name or ``module:function`` import path."""
    if name in registry:
        return registry[name]
    if ":" in name:
        module, _, attr = name.partition(":")
        try:
            return getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as err:
            raise ValueError(f"{group} reward term {name!r} could not be imported: {err}") from err
    raise ValueError(
        f"unknown {group} reward term {name!r}; registered: {', '.join(sorted(registry))} "
        f"(or give an import path 'package.module:function')"
    )


# --- hunters -------------------------------------------------------------------------


@hunter_term("encircle")
def r_encircle(ctx: RewardContext) -> torch.Tensor:
    """eq. (24): 1 if the hunter is within encircle_radius of the hunters' centroid."""
    p = ctx.params
    d_center = distance(ctx.geo.hunter_pos, ctx.geo.centroid)
    return (d_center <= p.encircle_radius).to(d_center.dtype) * p.encircle_reward


def nearest_other_hunter(pos: torch.Tensor) -> torch.Tensor:
    """``[3, n, B] -> [n, B]``: each hunter's distance to its nearest other hunter (inf with
    a single hunter)."""
    n = pos.shape[1]
    d = distance(pos.unsqueeze(2), pos.unsqueeze(1))  # [n, n, B]
    eye = torch.eye(n, dtype=torch.bool, device=pos.device).unsqueeze(-1)
    return d.masked_fill(eye, float("inf")).amin(1)


@hunter_term("holding")
def r_holding(ctx: RewardContext) -> torch.Tensor:
    """eq. (25): penalty for coming near another hunter (0 with a single hunter)."""
    p = ctx.params
    min_other = nearest_other_hunter(ctx.geo.hunter_pos)
    out = torch.zeros_like(min_other)
    out = torch.where(min_other <= p.holding_far, p.holding_mid_penalty, out)
    out = torch.where(min_other < p.holding_near, p.holding_near_penalty, out)
    return out


@hunter_term("hunting")
def r_hunting(ctx: RewardContext) -> torch.Tensor:
    """eq. (26), cases in priority: undetected 0; closer 2; team closer 1; else -1."""
    p, g = ctx.params, ctx.geo
    closer = g.dist < g.dist_prev
    team_closer = g.centroid_dist < g.centroid_dist_prev
    out = torch.where(team_closer, p.hunting_team_closer, p.hunting_farther).expand_as(g.dist)
    out = torch.where(closer, p.hunting_closer, out)
    detected = g.dist.amin(0) <= p.detect_radius
    return torch.where(detected, out, 0.0)


@hunter_term("finish")
def r_finish(ctx: RewardContext) -> torch.Tensor:
    """eq. (27): +100 on capture, -100 on timeout, collision or escape."""
    p = ctx.params
    o = ctx.outcome
    val = torch.where(o == int(Outcome.CAPTURED), p.finish_capture, 0.0)
    val = torch.where(o > int(Outcome.CAPTURED), p.finish_fail, val)
    return val.to(ctx.geo.dist.dtype).expand_as(ctx.geo.dist)


# --- potential-based shaping (Ng, Harada & Russell 1999) -----------------------------
def potential_difference(phi_prev: torch.Tensor, phi: torch.Tensor, outcome: torch.Tensor,
                         gamma: float, terminal_zero: bool = True) -> torch.Tensor:
    """``F = gamma Phi(s') - Phi(s)``, with ``Phi = 0`` at every terminal state (any outcome
    but RUNNING; timeouts are terminal here). Over a game the discounted sum of F
    telescopes to ``-Phi(s_0)``, whatever the players do: the shaping changes no optimal
    policy and no equilibrium (Devlin & Kudenko 2011), only how fast they are found.
    ``terminal_zero=False`` keeps the last state's own potential: the sum is then
    ``gamma^T Phi(s_T) - Phi(s_0)``, which also rewards ending close (not invariant)."""
    if not terminal_zero:
        return gamma * phi - phi_prev
    running = outcome == int(Outcome.RUNNING)
    return gamma * torch.where(running, phi, 0.0) - phi_prev


def team_distance(dist: torch.Tensor, centroid_dist: torch.Tensor, p: RewardParams):
    """``D = own d_i + centroid |c - e| + farthest max_j d_j`` per hunter, ``[n, B]``: with
    the centroid and farthest weights it pulls the team towards the capture rule's
    centroid and ring criteria (docs/game.md#outcomes)."""
    out = p.closing_own * dist
    if p.closing_centroid:
        out = out + p.closing_centroid * centroid_dist
    if p.closing_farthest:
        out = out + p.closing_farthest * dist.amax(0)
    return out


@hunter_term("closing")
def r_closing(ctx: RewardContext) -> torch.Tensor:
    """Potential-based closing: ``Phi_h = -gain * D / scale`` (:func:`team_distance`)."""
    p, g = ctx.params, ctx.geo
    k = p.closing_gain / p.closing_scale
    phi_prev = -k * team_distance(g.dist_prev, g.centroid_dist_prev, p)
    phi = -k * team_distance(g.dist, g.centroid_dist, p)
    return potential_difference(phi_prev, phi, ctx.outcome, p.shaping_gamma,
                                p.shaping_terminal_zero)


@hunter_term("intercepting")
def r_intercepting(ctx: RewardContext) -> torch.Tensor:
    """Potential-based aiming: ``Phi_h = -intercept_gain * ZEM / closing_scale`` (or, with
    ``intercept_log_scale`` rho, ``-intercept_gain * log(1 + ZEM / rho)``), with ZEM
    the zero-effort miss (:func:`rcmac.envs.rules.zero_effort_miss`): how close the evader
    would pass if both held course. It pays for steering onto a collision course at any
    range, where ``closing`` pays only once the distance falls, and it is what separates a
    1 m contact from a 3 m near miss long before the pass."""
    p, g = ctx.params, ctx.geo
    if g.rel_vel is None:
        raise ValueError("the intercepting term needs the step's velocities (AUVHuntEnv "
                         "passes them to step_geometry)")
    h, rho = p.intercept_horizon, p.intercept_log_scale
    miss_prev = zero_effort_miss(g.evader_pos_prev - g.hunter_pos_prev, g.rel_vel_prev, h)
    miss = zero_effort_miss(g.evader_pos - g.hunter_pos, g.rel_vel, h)
    if rho is None:
        k = p.intercept_gain / p.closing_scale
        phi_prev, phi = -k * miss_prev, -k * miss
    else:  # -gain log(1 + ZEM / rho): as much for 2 m -> 0.5 m as for 100 m -> 25 m
        phi_prev = -p.intercept_gain * torch.log1p(miss_prev / rho)
        phi = -p.intercept_gain * torch.log1p(miss / rho)
    return potential_difference(phi_prev, phi, ctx.outcome, p.shaping_gamma,
                                p.shaping_terminal_zero)


@hunter_term("separation")
def r_separation(ctx: RewardContext) -> torch.Tensor:
    """``separation_penalty`` while another hunter is within ``separation_radius`` (a
    collision at 1 m ends the game; 0 with a single hunter)."""
    p = ctx.params
    near = nearest_other_hunter(ctx.geo.hunter_pos) < p.separation_radius
    return near.to(ctx.geo.hunter_pos.dtype) * p.separation_penalty


# --- evader --------------------------------------------------------------------------


@evader_term("evading")
def r_evading(ctx: RewardContext) -> torch.Tensor:
    """eq. (29): 2 if the evader got closer to T, else -1."""
    p, g = ctx.params, ctx.geo
    closer = g.target_dist < g.target_dist_prev
    return torch.where(closer, p.evading_closer, p.evading_farther).to(g.target_dist.dtype)


@evader_term("escaping")
def r_escaping(ctx: RewardContext) -> torch.Tensor:
    """Potential-based approach to T: ``Phi_e = -gain * |e - T| / scale``."""
    p, g = ctx.params, ctx.geo
    k = p.escaping_gain / p.closing_scale
    return potential_difference(-k * g.target_dist_prev, -k * g.target_dist, ctx.outcome,
                                p.shaping_gamma, p.shaping_terminal_zero)


@evader_term("outcome")
def r_outcome(ctx: RewardContext) -> torch.Tensor:
    """The evader's own outcome reward: captured, escaped, timeout, hunters collided."""
    p, o = ctx.params, ctx.outcome
    table = torch.tensor([0.0, p.evader_captured, p.evader_collision, p.evader_escaped,
                          p.evader_timeout], dtype=ctx.geo.target_dist.dtype, device=o.device)
    return table[o]


@evader_term("opposed")
def r_opposed(ctx: RewardContext) -> torch.Tensor:
    """eq. (30): minus the hunters' mean reward (the zero-sum part)."""
    return -ctx.hunter_reward.mean(0)


class RewardFunction:
    """The weighted sum of the configured terms for each group."""

    def __init__(self, params: RewardParams):
        self.params = params
        self.hunter_terms = [
            (name, resolve_term(name, HUNTER_TERMS, "hunter"), float(w))
            for name, w in params.hunter_terms.items()
            if w is not None and float(w) != 0.0
        ]
        self.evader_terms = [
            (name, resolve_term(name, EVADER_TERMS, "evader"), float(w))
            for name, w in params.evader_terms.items()
            if w is not None and float(w) != 0.0
        ]

    def __call__(self, geo: StepGeometry, outcome: torch.Tensor):
        """Return ``(hunter_reward [n, B], evader_reward [B])``."""
        ctx = RewardContext(geo=geo, outcome=outcome, params=self.params)
        r_h = torch.zeros_like(geo.dist)
        for _, fn, w in self.hunter_terms:  # loop over a handful of terms, not agents
            r_h = r_h + w * fn(ctx)  # eq. (28)
        ctx.hunter_reward = r_h
        r_e = torch.zeros_like(geo.target_dist)
        for _, fn, w in self.evader_terms:
            r_e = r_e + w * fn(ctx)  # eq. (30)
        return r_h, r_e

    def terms(self, geo: StepGeometry, outcome: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each weighted term alone, keyed ``"hunters/<name>"`` / ``"evader/<name>"``."""
        ctx = RewardContext(geo=geo, outcome=outcome, params=self.params)
        out = {f"hunters/{n}": w * fn(ctx) for n, fn, w in self.hunter_terms}
        ctx.hunter_reward = sum(out.values(), torch.zeros_like(geo.dist))
        out.update({f"evader/{n}": w * fn(ctx) for n, fn, w in self.evader_terms})
        return out
