"""Capture, collision, escape and timeout (paper Sec. 3.2, 3.3.3; docs/game.md#outcomes).

Pure tensor functions on batched positions. The outcome of a step is decided
in a fixed priority: captured > collision > escaped > timeout.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import torch

from rcmac.envs.physics import closest_approach, closest_distance, distance


class Outcome(IntEnum):
    """The root ``"outcome"`` code of every game."""

    RUNNING = 0
    CAPTURED = 1
    COLLISION = 2
    ESCAPED = 3
    TIMEOUT = 4


@dataclass
class StepGeometry:
    """Distances of one step that the rules and the rewards share.

    Component-first, games last (see :mod:`rcmac.envs.physics`): ``n`` hunters,
    ``B`` games.
    """

    hunter_pos_prev: torch.Tensor  # [3, n, B]
    hunter_pos: torch.Tensor  # [3, n, B]
    evader_pos_prev: torch.Tensor  # [3, 1, B]
    evader_pos: torch.Tensor  # [3, 1, B]
    dist_prev: torch.Tensor  # [n, B]  hunter i - evader, start of step
    dist: torch.Tensor  # [n, B]  hunter i - evader, end of step
    centroid_prev: torch.Tensor  # [3, 1, B]
    centroid: torch.Tensor  # [3, 1, B]
    centroid_dist_prev: torch.Tensor  # [B]  |c - evader| start of step
    centroid_dist: torch.Tensor  # [B]  |c - evader| end of step
    contact_dist: torch.Tensor  # [n, B]  closest approach of hunter i to the evader
    target_dist_prev: torch.Tensor  # [B]  evader - T
    target_dist: torch.Tensor  # [B]
    # the evader's velocity relative to each hunter, start and end of step (when given)
    rel_vel_prev: torch.Tensor | None = None  # [3, n, B]
    rel_vel: torch.Tensor | None = None  # [3, n, B]


def step_geometry(
    hunter_pos_prev: torch.Tensor,
    hunter_pos: torch.Tensor,
    evader_pos_prev: torch.Tensor,
    evader_pos: torch.Tensor,
    target: torch.Tensor,
    hunter_vel_prev: torch.Tensor | None = None,
    hunter_vel: torch.Tensor | None = None,
    evader_vel_prev: torch.Tensor | None = None,
    evader_vel: torch.Tensor | None = None,
) -> StepGeometry:
    """Distances of a step from start and end positions.

    Args:
        hunter_pos_prev, hunter_pos: ``[3, n, B]``.
        evader_pos_prev, evader_pos: ``[3, 1, B]``.
        target: ``[3, 1]`` (or broadcastable).
        hunter_vel_prev, ..., evader_vel: optional world-frame velocities (same shapes as
            the positions), for the terms that predict where a pass will miss.
    """
    rel_vel_prev = rel_vel = None
    if hunter_vel is not None:
        rel_vel_prev, rel_vel = evader_vel_prev - hunter_vel_prev, evader_vel - hunter_vel
    c0 = hunter_pos_prev.mean(1, keepdim=True)
    c1 = hunter_pos.mean(1, keepdim=True)
    return StepGeometry(
        hunter_pos_prev=hunter_pos_prev,
        hunter_pos=hunter_pos,
        evader_pos_prev=evader_pos_prev,
        evader_pos=evader_pos,
        dist_prev=distance(hunter_pos_prev, evader_pos_prev),
        dist=distance(hunter_pos, evader_pos),
        centroid_prev=c0,
        centroid=c1,
        centroid_dist_prev=distance(c0, evader_pos_prev)[0],
        centroid_dist=distance(c1, evader_pos)[0],
        contact_dist=closest_approach(hunter_pos_prev, hunter_pos, evader_pos_prev, evader_pos),
        target_dist_prev=distance(evader_pos_prev, target)[0],
        target_dist=distance(evader_pos, target)[0],
        rel_vel_prev=rel_vel_prev,
        rel_vel=rel_vel,
    )


def zero_effort_miss(rel_pos: torch.Tensor, rel_vel: torch.Tensor,
                     horizon: float) -> torch.Tensor:
    """The zero-effort miss of guidance laws: how close the evader will pass each hunter if
    neither turns nor changes speed from here, looking ``horizon`` s ahead at most.

    ``t* = clamp(-(r . v) / |v|^2, 0, horizon)``, ``ZEM = |r + v t*|``; ``[n, B]`` from
    ``[3, n, B]`` (``r`` the evader's position relative to the hunter). Never more than the
    distance now (``t* = 0`` when they are parting or not moving).
    """
    return closest_distance(rel_pos, rel_vel, horizon)


def capture_flags(
    geo: StepGeometry,
    *,
    centroid_radius: float,
    ring_radius: float,
    contact_radius: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The paper's three capture criteria, each ``[B]`` bool (Sec. 3.2).

    1. centroid: |c - evader| < centroid_radius at the end of the step;
    2. ring: every hunter within ring_radius of the evader (inclusive) at the end;
    3. contact: some hunter's closest approach during the step < contact_radius.
    """
    centroid_ok = geo.centroid_dist < centroid_radius
    ring_ok = (geo.dist <= ring_radius).all(0)  # "within" is inclusive (docs/game.md#rewards)
    contact_ok = (geo.contact_dist < contact_radius).any(0)
    return centroid_ok, ring_ok, contact_ok


def hunter_pairs(n: int, device=None) -> tuple[torch.Tensor, torch.Tensor]:
    """Indices ``(i, j)`` of every unordered pair of hunters, ``i < j``."""
    iu = torch.triu_indices(n, n, offset=1, device=device)
    return iu[0], iu[1]


def hunter_collisions(
    hunter_pos_prev: torch.Tensor,
    hunter_pos: torch.Tensor,
    collision_radius: float,
    pairs: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> torch.Tensor:
    """``[B]`` bool: two hunters came closer than ``collision_radius`` during the step.

    Positions ``[3, n, B]``; ``pairs`` from :func:`hunter_pairs` (computed if omitted).
    """
    n = hunter_pos.shape[1]
    if n < 2 or collision_radius <= 0:
        return torch.zeros(hunter_pos.shape[2:], dtype=torch.bool, device=hunter_pos.device)
    i, j = pairs if pairs is not None else hunter_pairs(n, hunter_pos.device)
    d = closest_approach(hunter_pos_prev[:, i], hunter_pos[:, i],
                         hunter_pos_prev[:, j], hunter_pos[:, j])
    return (d < collision_radius).any(0)


def decide_outcome(
    captured: torch.Tensor,
    collided: torch.Tensor,
    escaped: torch.Tensor,
    timed_out: torch.Tensor,
) -> torch.Tensor:
    """Combine the four ``[B]`` bool events into an int64 outcome, first match wins."""
    outcome = torch.zeros(captured.shape, dtype=torch.long, device=captured.device)
    outcome = torch.where(timed_out, int(Outcome.TIMEOUT), outcome)
    outcome = torch.where(escaped, int(Outcome.ESCAPED), outcome)
    outcome = torch.where(collided, int(Outcome.COLLISION), outcome)
    outcome = torch.where(captured, int(Outcome.CAPTURED), outcome)
    return outcome
