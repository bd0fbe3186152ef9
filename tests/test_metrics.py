"""Episode bookkeeping across batches and the summary rates."""

import pytest
import torch
from tensordict import TensorDict

from rcmac.envs import AUVHuntEnv, Outcome
from rcmac.evaluation.metrics import EpisodeTracker, summarize, wilson_interval


def fake_batch(h_reward, e_reward, done, outcome, steps):
    B, T = done.shape
    return TensorDict({"next": {
        "hunters": TensorDict({"reward": h_reward}, [B, T, h_reward.shape[2]]),
        "evader": TensorDict({"reward": e_reward}, [B, T, 1]),
        "done": done.unsqueeze(-1), "outcome": outcome.unsqueeze(-1),
        "step_count": steps.unsqueeze(-1)}}, [B, T])


def test_tracker_sums_rewards_across_batches_and_resets():
    B, T = 2, 3
    h = torch.ones(B, T, 2, 1)
    h[:, :, 1] = 3.0  # team mean 2 per step
    e = -torch.ones(B, T, 1, 1)
    done1 = torch.tensor([[False, True, False], [False, False, False]])
    out1 = torch.tensor([[0, 1, 0], [0, 0, 0]])
    steps1 = torch.tensor([[1, 2, 1], [1, 2, 3]])
    tr = EpisodeTracker(B)
    eps = tr.update(fake_batch(h, e, done1, out1, steps1))
    assert len(eps) == 1 and eps[0].outcome == Outcome.CAPTURED and eps[0].steps == 2
    assert eps[0].hunters_reward == 4.0 and eps[0].evader_reward == -2.0
    done2 = torch.tensor([[False, False, True], [True, False, False]])
    out2 = torch.tensor([[0, 0, 3], [4, 0, 0]])
    steps2 = torch.tensor([[2, 3, 4], [4, 1, 2]])
    eps = tr.update(fake_batch(h, e, done2, out2, steps2))
    assert [(x.index, x.outcome, x.steps) for x in eps] == [(2, 4, 4), (3, 3, 4)]
    assert eps[0].hunters_reward == 8.0  # env 1: 3 + 1 steps
    assert eps[1].hunters_reward == 8.0  # env 0: 1 step left over + 3


def test_tracker_on_a_real_rollout_matches_reward_sums():
    env = AUVHuntEnv("B", num_envs=4, max_steps=6, seed=0)
    torch.manual_seed(0)
    roll = env.rollout(6, break_when_any_done=False)
    eps = EpisodeTracker(4).update(roll)
    assert len(eps) == 4 and all(e.outcome == Outcome.TIMEOUT and e.steps == 6 for e in eps)
    expected = roll["next", "hunters", "reward"].mean(dim=(-2, -1)).sum(1)
    assert sorted(e.hunters_reward for e in eps) == pytest.approx(sorted(expected.tolist()),
                                                                  abs=1e-4)


def test_summary_rates_and_first_capture():
    from rcmac.evaluation.metrics import Episode

    eps = [Episode(1, 3, 200, -50.0, 60.0), Episode(2, 1, 100, 120.0, -90.0),
           Episode(3, 1, 300, 100.0, -80.0), Episode(4, 4, 1024, -200.0, 150.0)]
    s = summarize(eps)
    assert s["capture_rate"] == 0.5 and s["escape_rate"] == 0.25 and s["timeout_rate"] == 0.25
    assert s["collision_rate"] == 0.0
    assert s["mean_steps_to_capture"] == 200 and s["first_capture_episode"] == 2
    assert s["hunters_mean_reward"] == pytest.approx(-7.5)
    assert s["evader_reward_per_step"] == pytest.approx(40 / 1624)
    lo, hi = wilson_interval(50, 100)
    assert lo < 0.5 < hi and hi - lo == pytest.approx(0.19, abs=0.01)
