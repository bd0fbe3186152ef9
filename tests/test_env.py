"""The TorchRL side of AUVHuntEnv: specs, batching, seeding, resets, errors."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import check_env_specs

from rcmac.envs import AUVHuntEnv, Outcome, get_scenario
from tests.helpers import eta_row, start_from


@pytest.mark.parametrize("scenario,kw", [("A", {}), ("B", {}), ("C", {}),
                                         ("random", {"n_hunters": 16})])
def test_check_env_specs(scenario, kw):
    env = AUVHuntEnv(scenario, num_envs=4, **kw)
    check_env_specs(env)
    n = env.n_hunters
    td = env.reset()
    assert td["hunters", "eta"].shape == (4, n, 7)
    assert td["evader", "eta"].shape == (4, 1, 7)
    assert td["hunters", "observation"].shape == (4, n, 8 + 4 * n + 1)
    assert td["evader", "observation"].shape == (4, 1, 8 + 4 * n + 4 + 1)
    assert td["state"].shape == (4, 8 * (n + 1) + 1)
    assert env.full_action_spec["hunters", "action"].shape == (4, n, 3)
    assert env.full_reward_spec["evader", "reward"].shape == (4, 1, 1)


def test_scenario_tables():
    b = get_scenario("B")
    assert b.n_hunters == 4 and b.hunter_v_max == 2.6 and b.evader_v_max == 2.5
    c = AUVHuntEnv("C", num_envs=1).reset()
    assert c["hunters", "eta"][0, :, :3].tolist() == [
        [200, 100, 80], [50, 200, 80], [450, 450, 40], [100, 450, 60], [100, 100, 100],
        [300, 450, 140]]
    assert c["evader", "eta"][0, 0, :3].tolist() == [350, 55, 65]
    assert AUVHuntEnv("a").scenario.hunter_v_max == 2.7


def test_batch_equals_games_stepped_alone():
    B, T = 5, 12
    env = AUVHuntEnv("B", num_envs=B, start_jitter=20.0, seed=7)
    td = env.reset()
    start_h, start_e = td["hunters", "eta"].clone(), td["evader", "eta"].clone()
    gen = torch.Generator().manual_seed(0)
    acts_h = torch.rand(T, B, 4, 3, generator=gen) * 2 - 1
    acts_e = torch.rand(T, B, 1, 3, generator=gen) * 2 - 1
    batch_out = []
    for t in range(T):
        td["hunters", "action"], td["evader", "action"] = acts_h[t], acts_e[t]
        out = env.step(td)["next"]
        batch_out.append(out)
        td = out
    for b in range(B):
        single = AUVHuntEnv("B", num_envs=1)
        s = start_from(single, start_h[b], start_e[b, 0])
        for t in range(T):
            s["hunters", "action"], s["evader", "action"] = acts_h[t, b:b + 1], acts_e[t, b:b + 1]
            s = single.step(s)["next"]
            for key in [("hunters", "observation"), ("evader", "observation"), "state",
                        ("hunters", "reward"), ("evader", "reward"), "outcome",
                        ("hunters", "eta")]:
                torch.testing.assert_close(s[key][0], batch_out[t][key][b], msg=str(key))


def test_seeding_makes_resets_and_rollouts_reproducible():
    def run(seed):
        torch.manual_seed(seed)
        env = AUVHuntEnv("random", n_hunters=5, num_envs=3, start_jitter=5.0)
        env.set_seed(seed)
        return env.rollout(20, break_when_any_done=False)

    a, b, c = run(3), run(3), run(4)
    assert torch.equal(a["next", "hunters", "eta"], b["next", "hunters", "eta"])
    assert torch.equal(a["next", "evader", "reward"], b["next", "evader", "reward"])
    assert not torch.equal(a["hunters", "eta"][:, 0], c["hunters", "eta"][:, 0])


def test_random_scenario_starts_inside_box_away_from_evader():
    env = AUVHuntEnv("random", n_hunters=32, num_envs=64, seed=0)
    td = env.reset()
    pos = td["hunters", "eta"][..., :3]
    assert (pos >= 20).all() and (pos[..., :2] <= 480).all() and (pos[..., 2] <= 180).all()
    gap = (pos - td["evader", "eta"][..., :3]).norm(dim=-1)
    assert (gap >= 20).float().mean() > 0.99


def test_nan_action_raises_naming_group():
    env = AUVHuntEnv("B", num_envs=2)
    td = env.rand_action(env.reset())
    td["evader", "action"][1, 0, 2] = float("nan")
    before = env.eta
    with pytest.raises(ValueError, match="group 'evader'.*env 1"):
        env.step(td)
    assert torch.equal(env.eta, before)  # nothing moved
    td = env.rand_action(env.reset())
    td["hunters", "action"][0, 3, 0] = float("inf")
    with pytest.raises(ValueError, match="group 'hunters'"):
        env.step(td)


def test_out_of_range_actions_are_clipped():
    env = AUVHuntEnv("A", num_envs=1)
    td = env.reset()
    td["hunters", "action"] = torch.tensor([[[9.0, -9.0, 9.0]]])
    td["evader", "action"] = torch.tensor([[[-3.0, 0.0, 0.0]]])
    a = env.step(td.clone())["next", "hunters", "eta"]
    env.reset()
    td["hunters", "action"] = torch.tensor([[[1.0, -1.0, 1.0]]])
    b = env.step(td.clone())["next", "hunters", "eta"]
    assert torch.equal(a, b)


def test_set_state_validation_names_env_and_value():
    env = AUVHuntEnv("B", num_envs=3)
    ok = [eta_row(100, 100, 50)] * 4
    hunters = torch.tensor([ok] * 3)
    hunters[2, 1, 0] = 600.0
    with pytest.raises(ValueError, match=r"env 2, hunters agent 1: x=600 lies outside the box"):
        start_from(env, hunters, eta_row(300, 300, 100))
    with pytest.raises(ValueError, match=r"env 0, evader agent 0: u=3 .*v_max"):
        start_from(env, ok, eta_row(300, 300, 100, u=3.0))
    with pytest.raises(ValueError, match="w=-1.5"):
        start_from(env, ok, eta_row(300, 300, 100, w=-1.5))
    with pytest.raises(ValueError, match="total speed"):
        start_from(env, ok, eta_row(300, 300, 100, u=2.4, w=0.9))
    with pytest.raises(ValueError, match="not finite"):
        start_from(env, ok, eta_row(300, float("nan"), 100))
    with pytest.raises(ValueError, match=r"\('evader', 'eta'\)"):
        env.reset(TensorDict({"hunters": TensorDict({"eta": hunters}, [3, 4])}, [3]),
                  set_state=True)


def test_plain_reset_ignores_state_in_tensordict():
    env = AUVHuntEnv("A", num_envs=2)
    td = start_from(env, [eta_row(10, 10, 10)], eta_row(300, 300, 100))
    assert td["hunters", "eta"][0, 0, 0].item() == 10
    td = env.reset(td)
    assert td["hunters", "eta"][0, 0, :3].tolist() == [200, 100, 80]


def test_set_state_wraps_heading_and_starts_from_state():
    env = AUVHuntEnv("A", num_envs=1)
    td = start_from(env, [eta_row(10, 10, 10, psi=3 * math.pi / 2)], eta_row(300, 300, 100))
    assert td["hunters", "eta"][0, 0, 3].item() == pytest.approx(-math.pi / 2, abs=1e-6)
    assert (td["step_count"] == 0).all() and (td["outcome"] == 0).all()


def test_partial_reset_mask_resets_only_chosen_games():
    env = AUVHuntEnv("A", num_envs=3)
    td = env.reset()
    for _ in range(4):
        td = env.rand_step(td)["next"]
    before = td["hunters", "eta"].clone()
    td["_reset"] = torch.tensor([[False], [True], [False]])
    out = env.reset(td)
    assert torch.equal(out["hunters", "eta"][[0, 2]], before[[0, 2]])
    assert out["hunters", "eta"][1, 0, :3].tolist() == [200, 100, 80]
    assert out["step_count"].flatten().tolist() == [4, 0, 4]


def test_unknown_parameters_and_bad_values_fail_clearly():
    with pytest.raises(TypeError, match="unknown parameter.*'max_step'"):
        AUVHuntEnv("A", max_step=3)
    with pytest.raises(ValueError, match="unknown scenario 'D'"):
        AUVHuntEnv("D")
    with pytest.raises(ValueError, match="num_envs=0"):
        AUVHuntEnv("A", num_envs=0)
    with pytest.raises(ValueError, match="capture_rule"):
        AUVHuntEnv("A", capture_rule="touch")
    with pytest.raises(ValueError, match="n_hunters=0"):
        AUVHuntEnv("random", n_hunters=0)
    with pytest.raises(ValueError, match="only for scenario 'random'"):
        AUVHuntEnv("B", n_hunters=3)


def test_partial_resets_inside_collector():
    # a huge collision radius makes some random-start games end at once, others time out
    env = AUVHuntEnv("random", n_hunters=2, num_envs=8, collision_radius=150.0, max_steps=5,
                     seed=1)
    collector = Collector(env, None, frames_per_batch=8 * 12, total_frames=8 * 12)
    batch = next(iter(collector))
    collector.shutdown()
    done = batch["next", "done"].squeeze(-1)  # [8, 12]
    steps = batch["step_count"].squeeze(-1)
    next_steps = batch["next", "step_count"].squeeze(-1)
    assert done.any() and (~done).any()
    outcomes = set(batch["next", "outcome"].squeeze(-1)[done].tolist())
    assert {int(Outcome.COLLISION), int(Outcome.TIMEOUT)} <= outcomes
    ended_early = (done & (next_steps < 5)).any(-1)
    assert ended_early.any() and (~ended_early).any()  # games end at different times
    for b in range(8):
        for t in range(11):
            if done[b, t]:
                assert steps[b, t + 1] == 0  # that game alone starts afresh
            else:
                assert steps[b, t + 1] == next_steps[b, t]
    assert (next_steps == steps + 1).all()
