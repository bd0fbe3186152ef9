"""Physical and rule parameters of the game, with their units (docs/game.md).

These dataclasses are plain data; the Hydra schema in ``conf/`` mirrors them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


def nonfinite(value):
    """The first NaN or infinite float in ``value`` (a number, or lists, tuples and dicts of
    them), or None."""
    if isinstance(value, float) and not math.isfinite(value):
        return value
    if isinstance(value, (list, tuple)):
        value = list(value)
    elif isinstance(value, dict):
        value = list(value.values())
    else:
        return None
    for v in value:
        bad = nonfinite(v)
        if bad is not None:
            return bad
    return None


def check_finite(obj, prefix: str = "", allow_inf: tuple[str, ...] = ()) -> None:
    """Raise ``ValueError`` naming the first field of the dataclass ``obj`` that holds NaN or
    inf (a comparison such as ``x > 0`` lets NaN through). ``allow_inf``: fields where an
    infinite value means something (never NaN)."""
    from dataclasses import fields

    for f in fields(obj):
        v = getattr(obj, f.name)
        bad = nonfinite(v)
        if bad is not None and (math.isnan(bad) or f.name not in allow_inf):
            raise ValueError(f"{prefix}{f.name}={v}: must be a finite number")


@dataclass
class GameParams:
    """Everything about the world, the vehicles and the capture rules.

    Attributes:
        box: (x, y, z) extent of the box in metres; the box is ``[0, box]``.
        target: the evader's escape target T (m), just outside the y = box_y wall.
        escape_radius: the evader escapes within this distance of T (m).
        dt: time step (s).
        du_max: forward-speed change per unit action per step (m/s).
        dw_max: vertical-speed change per unit action per step (m/s).
        dpsi_max: heading change per unit action per step (rad).
        w_max: vertical-speed limit (m/s); the total speed limit v_max is per scenario.
        max_steps: steps before a timeout.
        capture_rule: ``"paper"`` (all three criteria) or ``"contact"`` (only contact).
        capture_centroid_radius: criterion 1, hunters' centroid to evader < this (m).
        capture_ring_radius: criterion 2, every hunter within this of the evader (m).
        capture_contact_radius: criterion 3, closest approach of some hunter < this (m).
        collision_radius: two hunters closer than this (closest approach) collide (m).
        observe_velocity: every agent also sees the others' velocities relative to its own.
        observe_turn_rate: every agent also sees the others' turn rates (their last step's
            heading change): where a turning vehicle will be next.
        near_field_radius: every agent also sees ``min(d, R) / R`` to each other (m), or None.
        near_field_vector: with ``near_field_radius`` R, also the vector to each other agent
            as ``d_vec / max(|d|, R)``: metres within R, the direction beyond it.
        body_frame: bearings (and relative velocities) are measured from the observer's own
            heading instead of the world's +X axis: "turn towards it" becomes a function of
            one feature (sin of the relative bearing) instead of a product of two.
        state_relative: the global state (the centralised critics' input) also holds each
            hunter's features of the evader as its observation has them (relative bearing,
            distance, with the options above their velocity and near field).
        shield_radius: the hunters' separation shield (docs/game.md#shield): a hunter whose
            action would bring it nearer than this (m) to another hunter within
            ``shield_lookahead`` s is steered apart before it moves; 0 = off (the paper).
        shield_push_radius: the radius (m) of the push that steers it apart.
        shield_lookahead: how far ahead (s) the shield looks for a pair's closest approach.
        shield_gain: the strength of its push against the hunter's own intended direction.
        shield_right_of_way: the hunter nearest the evader keeps its action (it is the one
            making contact) and the others give way to it alone; false: every hunter of a
            pair is steered.
    """

    box: tuple[float, float, float] = (500.0, 500.0, 200.0)
    target: tuple[float, float, float] = (100.0, 502.0, 175.0)
    escape_radius: float = 5.0
    dt: float = 1.0
    du_max: float = 0.5
    dw_max: float = 0.3
    dpsi_max: float = math.pi / 6
    w_max: float = 1.0
    max_steps: int = 1024
    capture_rule: str = "paper"
    capture_centroid_radius: float = 5.0
    capture_ring_radius: float = 10.0
    capture_contact_radius: float = 1.0
    collision_radius: float = 1.0
    observe_velocity: bool = False
    observe_turn_rate: bool = False
    near_field_radius: float | None = None
    near_field_vector: bool = False
    body_frame: bool = False
    state_relative: bool = False
    shield_radius: float = 0.0
    shield_push_radius: float = 4.0
    shield_lookahead: float = 2.0
    shield_gain: float = 2.0
    shield_right_of_way: bool = False

    def __post_init__(self) -> None:
        self.box = tuple(float(b) for b in self.box)
        self.target = tuple(float(t) for t in self.target)
        check_finite(self, "invalid game parameters: ")
        problems = []
        if len(self.box) != 3 or min(self.box) <= 0:
            problems.append(f"box={self.box}: three positive extents (m)")
        for name in ("escape_radius", "dt", "du_max", "dw_max", "dpsi_max", "w_max",
                     "capture_centroid_radius", "capture_ring_radius",
                     "capture_contact_radius"):
            if not getattr(self, name) > 0:
                problems.append(f"{name}={getattr(self, name)}: must be > 0")
        if self.near_field_radius is not None and not self.near_field_radius > 0:
            problems.append(f"near_field_radius={self.near_field_radius}: > 0 (m), or null")
        if self.near_field_vector and self.near_field_radius is None:
            problems.append("near_field_vector=true needs near_field_radius (m): the vector "
                            "is scaled by it")
        if self.collision_radius < 0:
            problems.append(f"collision_radius={self.collision_radius}: must be >= 0")
        for name in ("shield_radius", "shield_push_radius", "shield_lookahead", "shield_gain"):
            if getattr(self, name) < 0:
                problems.append(f"{name}={getattr(self, name)}: must be >= 0 "
                                "(shield_radius=0 turns the shield off)")
        if int(self.max_steps) < 1:
            problems.append(f"max_steps={self.max_steps}: must be >= 1")
        if self.capture_rule not in ("paper", "contact"):
            problems.append(f"capture_rule={self.capture_rule!r}: 'paper' or 'contact'")
        if self.capture_centroid_radius > self.capture_ring_radius:
            problems.append(
                f"capture_centroid_radius={self.capture_centroid_radius} > capture_ring_radius="
                f"{self.capture_ring_radius}: with every hunter inside the ring the centroid is "
                "too, so the centroid test would never decide; keep it <= the ring"
            )
        if self.capture_contact_radius > self.capture_ring_radius:
            problems.append(
                f"capture_contact_radius={self.capture_contact_radius} > capture_ring_radius="
                f"{self.capture_ring_radius}: the contact radius must not exceed the ring"
            )
        if problems:
            raise ValueError("invalid game parameters: " + "; ".join(problems))


@dataclass
class RewardParams:
    """Thresholds and weights of the reward terms (paper eq. 24-30, docs/game.md#rewards).

    ``hunter_terms`` / ``evader_terms`` map a registered term name (or an import
    path ``"package.module:function"``) to its weight; weight 0 removes a term, a new
    name adds one (see :mod:`rcmac.envs.rewards`). Hydra merges a config's map into the
    default one, so from a config file or the command line a term is removed by weight 0,
    not by leaving its name out.
    """

    encircle_radius: float = 10.0
    encircle_reward: float = 1.0
    holding_far: float = 15.0
    holding_near: float = 10.0
    holding_mid_penalty: float = -0.5
    holding_near_penalty: float = -1.0
    detect_radius: float = math.inf
    hunting_closer: float = 2.0
    hunting_team_closer: float = 1.0
    hunting_farther: float = -1.0
    finish_capture: float = 100.0
    finish_fail: float = -100.0
    evading_closer: float = 2.0
    evading_farther: float = -1.0
    # --- outcome and potential-based terms (docs/game.md#shaped-rewards), off by default
    shaping_gamma: float = 0.99  # gamma of F = gamma Phi(s') - Phi(s): use the learners' own
    shaping_terminal_zero: bool = True  # Phi = 0 at the end of a game (the invariant form)
    closing_gain: float = 1.0  # hunters' Phi = -gain * D / closing_scale
    closing_scale: float = 10.0  # metres per unit of potential
    closing_own: float = 1.0  # D = own * d_i + centroid * |c - e| + farthest * max_j d_j
    closing_centroid: float = 0.0
    closing_farthest: float = 0.0
    intercept_gain: float = 1.0  # intercepting: Phi = -gain * zero-effort miss / closing_scale
    intercept_horizon: float = 60.0  # s: how far ahead the zero-effort miss looks
    intercept_log_scale: float | None = None  # rho (m): Phi = -gain log(1 + ZEM / rho) instead
    escaping_gain: float = 1.0  # the evader's Phi = -gain * |e - T| / closing_scale
    separation_radius: float = 3.0  # separation: penalty while another hunter is this close (m)
    separation_penalty: float = -1.0
    evader_captured: float = -100.0  # the evader's outcome term
    evader_escaped: float = 100.0
    evader_timeout: float = 50.0
    evader_collision: float = 100.0
    hunter_terms: dict[str, float] = field(
        default_factory=lambda: {"encircle": 1.0, "holding": 1.0, "hunting": 1.0, "finish": 1.0}
    )
    evader_terms: dict[str, float] = field(
        default_factory=lambda: {"evading": 1.0, "opposed": 1.0}
    )

    def __post_init__(self) -> None:
        check_finite(self, "reward: ", allow_inf=("detect_radius",))  # inf: always detected
        if self.holding_near > self.holding_far:
            raise ValueError(
                f"reward: holding_near={self.holding_near} must be <= holding_far={self.holding_far}"
            )
        if not self.detect_radius > 0:
            raise ValueError(f"reward: detect_radius={self.detect_radius} must be > 0")
        if not 0 < self.shaping_gamma <= 1:
            raise ValueError(f"reward: shaping_gamma={self.shaping_gamma} must be in (0, 1]")
        if not self.intercept_horizon >= 0:
            raise ValueError(f"reward: intercept_horizon={self.intercept_horizon} must be >= 0 (s)")
        if self.intercept_log_scale is not None and not self.intercept_log_scale > 0:
            raise ValueError(f"reward: intercept_log_scale={self.intercept_log_scale} must be "
                             "> 0 (m), or null")
        if not self.closing_scale > 0:
            raise ValueError(f"reward: closing_scale={self.closing_scale} must be > 0")
        if not self.separation_radius >= 0:
            raise ValueError(f"reward: separation_radius={self.separation_radius} must be >= 0")
