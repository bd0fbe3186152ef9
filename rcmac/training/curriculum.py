"""Curricula: game parameters that move from easy values to the configured game's own
during training (docs/training.md#curriculum), as one pure function of the budget used.

Being a function of the budget alone (frames, episodes or minutes, whichever runs out
first), a resumed run recomputes its stage instead of storing it.
"""

from __future__ import annotations

from collections.abc import Mapping


def curriculum_stage(curriculum: Mapping, final: Mapping[str, float],
                     used: float) -> dict[str, float]:
    """The value of every curriculum parameter once ``used`` (a share of the budget) is spent.

    Args:
        curriculum: parameter -> ``CurriculumConfig`` (``start``, ``until``).
        final: the configured game's values (``AUVHuntEnv.stage()`` before any change).
        used: the share of the training budget used, in [0, 1].

    Each parameter moves linearly from ``start`` at 0 to ``final`` at ``until`` and stays
    there: the last stage is the game itself.
    """
    out = {}
    for key, c in curriculum.items():
        progress = min(1.0, max(0.0, used) / c.until)
        out[key] = c.start + (final[key] - c.start) * progress
    return out
