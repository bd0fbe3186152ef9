"""Slow: RCMAC reaches the differential game's global optimum (docs/algorithm.md#differential-game). `make test-slow`."""

import pytest
import torch

from rcmac.training.differential_game import train_differential_game


@pytest.mark.slow
def test_rcmac_reaches_global_optimum_in_most_seeds():
    torch.set_num_threads(1)
    results = [train_differential_game(seed) for seed in range(5)]
    wins = [r["success"] and all(abs(m - 5) < 1 for m in r["action_means"]) for r in results]
    assert sum(wins) >= 4, [(r["return"], r["action_means"]) for r in results]
