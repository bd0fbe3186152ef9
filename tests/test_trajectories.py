"""3-D trajectory plots: from a rollout or from plain position arrays to a PNG."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rcmac.envs import AUVHuntEnv, Outcome
from rcmac.evaluation.trajectories import (
    extract_trajectories,
    plot_trajectories,
    record_episodes,
)
from rcmac.policies import make_scripted_policy

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    width, height = (int.from_bytes(data[16 + 4 * i: 20 + 4 * i], "big") for i in range(2))
    return data, width, height


def _assert_non_trivial_png(path):
    import matplotlib.image as mpimg

    data, width, height = _png_size(path)
    assert width >= 400 and height >= 300 and len(data) > 20_000
    img = mpimg.imread(path)
    assert img.shape[:2] == (height, width)
    # many distinct colours: lines, markers and text, not a blank canvas
    colours = np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 50


@pytest.fixture(scope="module")
def rollout():
    env = AUVHuntEnv("B", num_envs=3, start_jitter=10.0, seed=2, max_steps=400)
    return record_episodes(env, make_scripted_policy(env, "intercept", "straight"))


def test_record_episodes_plays_each_game_to_its_end(rollout):
    assert rollout.batch_size[0] == 3
    games = extract_trajectories(rollout)
    assert len(games) == 3
    for g, game in enumerate(games):
        assert game.outcome != Outcome.RUNNING
        assert game.hunters.shape == (game.steps + 1, 4, 3)
        assert game.evader.shape == (game.steps + 1, 3)
        # the last point is where the env says the game ended
        end = rollout["next", "evader", "eta"][g, game.steps - 1, 0, :3].numpy()
        assert np.allclose(game.evader[-1], end)
        assert int(rollout["next", "outcome"][g, game.steps - 1]) == int(game.outcome)


def test_plot_from_rollout(rollout, tmp_path):
    path = plot_trajectories(rollout, tmp_path / "figs" / "b.png", title="B: intercept")
    assert path.exists()
    _assert_non_trivial_png(path)


def test_plot_from_arrays_and_pairs(tmp_path):
    t = np.linspace(0, 1, 50)[:, None]
    evader = np.hstack((350 - 250 * t, 55 + 440 * t, 65 + 100 * t))
    hunter = np.hstack((200 + 0 * t, 100 + 300 * t, 80 + 50 * t))
    stacked = np.stack((hunter, evader), axis=1)  # [T, n_h + 1, 3]
    games = extract_trajectories([stacked, (hunter, evader)])
    assert len(games) == 2 and games[1].hunters.shape == (50, 1, 3)
    path = plot_trajectories([stacked, (torch.tensor(hunter), evader)], tmp_path / "a.png")
    _assert_non_trivial_png(path)
    with pytest.raises(ValueError, match="positions"):
        extract_trajectories([np.zeros((10, 3))])
    with pytest.raises(ValueError, match="no game"):
        plot_trajectories([], tmp_path / "none.png")
