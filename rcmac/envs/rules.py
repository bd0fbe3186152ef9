"""Capture, collision, escape and timeout (paper Sec. 3.2, 3.3.3; SPEC 2.6).

Pure tensor functions on batched positions. The outcome of a step is decided
in a fixed priority: captured > collision > escaped > timeout.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import torch

from rcmac.envs.physics import closest_approach, pairwise_closest_approach


class Outcome(IntEnum):
    """The root ``"outcome"`` code of every game."""

    RUNNING = 0
    CAPTURED = 1
    COLLISION = 2
    ESCAPED = 3
    TIMEOUT = 4


@dataclass
class StepGeometry:
    """Distances of one step that the rules and the rewards share (all ``[B, ...]``)."""

    hunter_pos_prev: torch.Tensor  # [B, n, 3]
    hunter_pos: torch.Tensor  # [B, n, 3]
    evader_pos_prev: torch.Tensor  # [B, 3]
    evader_pos: torch.Tensor  # [B, 3]
    dist_prev: torch.Tensor  # [B, n]   hunter i - evader, start of step
    dist: torch.Tensor  # [B, n]   hunter i - evader, end of step
    centroid_prev: torch.Tensor  # [B, 3]
    centroid: torch.Tensor  # [B, 3]
    centroid_dist_prev: torch.Tensor  # [B]  |c - evader| start of step
    centroid_dist: torch.Tensor  # [B]  |c - evader| end of step
    contact_dist: torch.Tensor  # [B, n]  closest approach of hunter i to the evader
    target_dist_prev: torch.Tensor  # [B]  evader - T
    target_dist: torch.Tensor  # [B]


def step_geometry(
    hunter_pos_prev: torch.Tensor,
    hunter_pos: torch.Tensor,
    evader_pos_prev: torch.Tensor,
    evader_pos: torch.Tensor,
    target: torch.Tensor,
) -> StepGeometry:
    """Compute the distances of a step from start and end positions."""
    e0 = evader_pos_prev.unsqueeze(-2)
    e1 = evader_pos.unsqueeze(-2)
    c0 = hunter_pos_prev.mean(-2)
    c1 = hunter_pos.mean(-2)
    return StepGeometry(
        hunter_pos_prev=hunter_pos_prev,
        hunter_pos=hunter_pos,
        evader_pos_prev=evader_pos_prev,
        evader_pos=evader_pos,
        dist_prev=torch.linalg.vector_norm(hunter_pos_prev - e0, dim=-1),
        dist=torch.linalg.vector_norm(hunter_pos - e1, dim=-1),
        centroid_prev=c0,
        centroid=c1,
        centroid_dist_prev=torch.linalg.vector_norm(c0 - evader_pos_prev, dim=-1),
        centroid_dist=torch.linalg.vector_norm(c1 - evader_pos, dim=-1),
        contact_dist=closest_approach(hunter_pos_prev, hunter_pos, e0, e1),
        target_dist_prev=torch.linalg.vector_norm(evader_pos_prev - target, dim=-1),
        target_dist=torch.linalg.vector_norm(evader_pos - target, dim=-1),
    )


def capture_flags(
    geo: StepGeometry,
    *,
    centroid_radius: float,
    ring_radius: float,
    contact_radius: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The paper's three capture criteria, each ``[B]`` bool (Sec. 3.2).

    1. centroid: |c - evader| < centroid_radius at the end of the step;
    2. ring: every hunter within ring_radius of the evader (strict) at the end;
    3. contact: some hunter's closest approach during the step < contact_radius.
    """
    centroid_ok = geo.centroid_dist < centroid_radius
    ring_ok = (geo.dist < ring_radius).all(-1)
    contact_ok = (geo.contact_dist < contact_radius).any(-1)
    return centroid_ok, ring_ok, contact_ok


def hunter_collisions(
    hunter_pos_prev: torch.Tensor, hunter_pos: torch.Tensor, collision_radius: float
) -> torch.Tensor:
    """``[B]`` bool: two hunters came closer than ``collision_radius`` during the step."""
    n = hunter_pos.shape[-2]
    if n < 2 or collision_radius <= 0:
        return torch.zeros(hunter_pos.shape[:-2], dtype=torch.bool, device=hunter_pos.device)
    d = pairwise_closest_approach(hunter_pos_prev, hunter_pos)
    iu = torch.triu_indices(n, n, offset=1, device=hunter_pos.device)
    return (d[..., iu[0], iu[1]] < collision_radius).any(-1)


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
