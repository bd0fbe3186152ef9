"""The differential "max of two quadratics" game (docs/algorithm.md#differential-game) and a smoke run of its RCMAC loop."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rcmac.envs.differential_game import DifferentialGameEnv, max_of_two_quadratics


def test_check_env_specs():
    check_env_specs(DifferentialGameEnv(num_envs=3))
    check_env_specs(DifferentialGameEnv(num_envs=1, group="players"))


def _play(actions):
    a = torch.as_tensor(actions, dtype=torch.float32)  # [B, 2] in [-1, 1]
    env = DifferentialGameEnv(num_envs=a.shape[0])
    td = env.reset()
    td["agents", "action"] = a.unsqueeze(-1)
    return env.step(td)["next"]


def test_reward_values_at_the_optima():
    nxt = _play([[0.5, 0.5], [-0.5, -0.5], [1.0, 1.0], [-1.0, 1.0], [3.0, 3.0]])
    r = nxt["agents", "reward"]
    assert r.shape == (5, 2, 1)
    torch.testing.assert_close(r[:, 0], r[:, 1])  # shared reward
    assert r[0, 0, 0].item() == pytest.approx(10.0)  # global maximum at (5, 5)
    assert r[1, 0, 0].item() == pytest.approx(0.0, abs=1e-6)  # local maximum at (-5, -5)
    assert r[2, 0, 0].item() == pytest.approx(-40.0)  # (10, 10): f2 = -40 > f1 = -120
    assert r[3, 0, 0].item() == pytest.approx(-200.0 / 3.0)  # (-10, 10): f1 wins
    assert r[4, 0, 0].item() == pytest.approx(-40.0)  # actions are clipped to [-1, 1]
    assert nxt["done"].all() and nxt["terminated"].all() and not nxt["truncated"].any()
    assert nxt["agents", "terminated"].all()


def test_function_and_constant_observation():
    assert max_of_two_quadratics(torch.tensor(5.0), torch.tensor(5.0)) == 10.0
    assert max_of_two_quadratics(torch.tensor(-5.0), torch.tensor(-5.0)).abs() < 1e-6
    grid = torch.linspace(-10, 10, 201)
    a1, a2 = torch.meshgrid(grid, grid, indexing="ij")
    assert max_of_two_quadratics(a1, a2).max() == pytest.approx(10.0)
    env = DifferentialGameEnv(num_envs=2)
    td = env.reset()
    assert torch.equal(td["agents", "observation"], torch.ones(2, 2, 1))
    td["agents", "action"] = torch.zeros(2, 2, 1)
    nxt = env.step(td)["next"]
    assert torch.equal(nxt["agents", "observation"], td["agents", "observation"])
    with pytest.raises(ValueError, match="non-finite"):
        td["agents", "action"] = torch.full((2, 2, 1), float("nan"))
        env.step(td)


def test_training_loop_smoke():
    from rcmac.training.differential_game import train_differential_game

    r = train_differential_game(0, episodes=20, episodes_per_iteration=10, updates_per_iteration=2,
                                batch_size=16, prior_window=16, num_cells=(8,))
    assert set(r) >= {"seed", "return", "action_means", "competitor_means", "success",
                      "seconds", "history"}
    assert len(r["history"]) == 2 and len(r["action_means"]) == 2
    assert all(-10 <= a <= 10 for a in r["action_means"])
