"""The hunters' separation shield (env.game.shield_radius, docs/game.md#shield)."""

import math

import pytest
import torch

from rcmac.envs import AUVHuntEnv, GameParams, Outcome
from rcmac.envs.shield import shield_actions
from rcmac.envs.steering import VehicleLimits
from rcmac.policies.scripted import InterceptHunters, JointPolicy, PotentialFieldEvader
from tests.helpers import act, eta_row, start_from

LIMITS = VehicleLimits(v_max=2.6)


def test_actions_of_hunters_far_apart_pass_unchanged():
    g = torch.Generator().manual_seed(0)
    eta = torch.zeros(16, 3, 7)
    eta[..., :3] = torch.rand(16, 3, 3, generator=g) * 400 + 50
    eta[:, 1, :3] = eta[:, 0, :3] + torch.tensor([30.0, 0.0, 0.0])  # closest pair 30 m apart
    eta[:, 2, :3] = eta[:, 0, :3] + torch.tensor([0.0, 30.0, 0.0])
    eta[..., 3] = torch.rand(16, 3, generator=g) * 6 - 3
    eta[..., 4] = 2.0
    action = torch.rand(16, 3, 3, generator=g) * 2 - 1
    out, shielded = shield_actions(eta, action, LIMITS, radius=4.0)
    assert not shielded.any()
    assert torch.equal(out, action)


def test_an_off_shield_changes_nothing():
    eta = torch.zeros(2, 2, 7)
    eta[:, 1, 0] = 0.5  # 0.5 m apart, about to collide
    action = torch.ones(2, 2, 3)
    out, shielded = shield_actions(eta, action, LIMITS, radius=0.0)
    assert torch.equal(out, action) and not shielded.any()


def _head_on(shield_radius: float):
    """Two hunters 12 m apart flying at each other at 2.6 m/s, holding course (zero actions)."""
    env = AUVHuntEnv(scenario="random", n_hunters=2, num_envs=4, seed=0,
                     shield_radius=shield_radius)
    td = start_from(env, [eta_row(100, 100, 100, 0.0, 2.6), eta_row(112, 100, 100, math.pi, 2.6)],
                    eta_row(400, 400, 100))
    outcomes, shielded = [], []
    for _ in range(10):
        td = act(env, td)
        outcomes.append(int(td["outcome"][0]))
        shielded.append(bool(td["shielded"][0]))
        if outcomes[-1] != int(Outcome.RUNNING):
            break
    return outcomes, shielded


def test_two_hunters_on_a_collision_course_collide_without_the_shield():
    outcomes, shielded = _head_on(0.0)
    assert outcomes[-1] == int(Outcome.COLLISION) and len(outcomes) <= 3
    assert not any(shielded)


def test_the_shield_steers_two_hunters_on_a_collision_course_apart():
    outcomes, shielded = _head_on(2.0)
    assert all(o == int(Outcome.RUNNING) for o in outcomes), outcomes
    assert shielded[0], "the shield acts as soon as the pair's closest approach is within 2 m"


def test_a_hunter_with_the_right_of_way_keeps_its_action_and_the_other_gives_way():
    eta = torch.zeros(1, 2, 7)
    eta[0, 1, 0] = 6.0            # 6 m apart on the x axis ...
    eta[0, 0, 4] = 2.6            # ... flying at each other
    eta[0, 1, 3], eta[0, 1, 4] = math.pi, 2.6
    action = torch.zeros(1, 2, 3)
    both, shielded = shield_actions(eta, action, LIMITS, radius=2.0)
    assert shielded.all() and not torch.equal(both[0, 0], action[0, 0])
    out, shielded = shield_actions(eta, action, LIMITS, radius=2.0,
                                   right_of_way=torch.tensor([[True, False]]))
    assert shielded.tolist() == [[False, True]]
    assert torch.equal(out[0, 0], action[0, 0])
    assert torch.equal(out[0, 1], both[0, 1])


def test_with_the_right_of_way_the_hunter_nearest_the_evader_holds_its_course():
    """Two hunters head-on, the evader behind hunter 0: behind the shield with
    ``shield_right_of_way`` hunter 0 flies on as it chose, hunter 1 turns away alone, and
    they do not collide."""
    headings = {}
    for right_of_way in (False, True):
        env = AUVHuntEnv(scenario="random", n_hunters=2, num_envs=4, seed=0, shield_radius=2.0,
                         shield_right_of_way=right_of_way)
        td = start_from(env, [eta_row(100, 100, 100, 0.0, 2.6),
                              eta_row(112, 100, 100, math.pi, 2.6)], eta_row(60, 100, 100))
        for _ in range(8):
            td = act(env, td)
            assert int(td["outcome"][0]) == int(Outcome.RUNNING)
        headings[right_of_way] = td["hunters", "eta"][0, :, 3]
    assert float(headings[True][0]) == 0.0       # its zero action, as chosen
    assert float(headings[False][0]) != 0.0      # without the right of way both turn
    assert float(headings[True][1]) != math.pi


def _scenario_c(shield_radius: float, separation: float) -> tuple[float, float]:
    """The intercept hunters (with their own separation push of ``separation`` m) against the
    potential-field evader in scenario C: the share of games ending in a hunter collision,
    and the share of steps in which the shield acted."""
    env = AUVHuntEnv(scenario="c", num_envs=24, seed=0, shield_radius=shield_radius,
                     start_jitter=10.0)
    hunters = InterceptHunters(VehicleLimits.from_env(env, "hunters"), separation=separation)
    evader = PotentialFieldEvader(VehicleLimits.from_env(env, "evader"))
    roll = env.rollout(400, JointPolicy({"hunters": hunters, "evader": evader}),
                       break_when_any_done=False)
    out = roll["next", "outcome"].squeeze(-1)
    first = out[torch.arange(24), (out != 0).float().argmax(1)]  # each game's first end
    return (float((first == int(Outcome.COLLISION)).float().mean()),
            float(roll["next", "shielded"].float().mean()))


def test_the_shield_keeps_hunters_without_a_separation_push_from_colliding_in_c():
    """The intercept hunters with their own separation push turned off collide in most games
    of scenario C; the same hunters behind the shield collide in few."""
    assert _scenario_c(0.0, separation=0.0)[0] >= 0.8
    assert _scenario_c(2.0, separation=0.0)[0] <= 0.2


def test_the_shield_seldom_acts_on_hunters_that_keep_apart_themselves():
    collided, shielded = _scenario_c(2.0, separation=4.0)
    assert collided <= 0.1 and shielded < 0.05


@pytest.mark.parametrize("name", ["shield_radius", "shield_push_radius", "shield_lookahead",
                                  "shield_gain"])
def test_a_negative_shield_setting_is_refused_by_name(name):
    with pytest.raises(ValueError, match=name):
        GameParams(**{name: -1.0})


def test_test_episodes_report_how_often_the_shield_acted():
    from rcmac.evaluation.evaluate import evaluation_summary, play_test_episodes

    def summary(shield_radius: float) -> dict:
        env = AUVHuntEnv(scenario="c", num_envs=4, seed=0, shield_radius=shield_radius,
                         max_steps=150)
        hunters = InterceptHunters(VehicleLimits.from_env(env, "hunters"), separation=0.0)
        evader = PotentialFieldEvader(VehicleLimits.from_env(env, "evader"))
        episodes, _ = play_test_episodes(env, JointPolicy({"hunters": hunters,
                                                           "evader": evader}), record=0)
        return evaluation_summary(episodes)

    assert "shielded_step_share" not in summary(0.0)
    assert 0.0 < summary(2.0)["shielded_step_share"] < 1.0


def test_the_team_preset_shields_and_guides_the_hunters(tmp_path):
    """``+preset=team`` (for B and C): the games have the shield and the hunters imitate the
    intercept with a floor of 2."""
    from rcmac.api import compose
    from rcmac.training.trainer import Trainer

    cfg = compose(["+preset=[make_train,hunt,team]", "algo=rcmac_hunt", "scenario=c",
                   f"run_dir={tmp_path}", "env.num_envs=4", "train.max_frames=1000"])
    trainer = Trainer(cfg)
    assert trainer.env.game.shield_radius == 2.0
    assert set(trainer._imitate) == {"hunters"}
    trainer.counters["frames"] = 1000
    trainer._schedule_imitation()
    assert trainer.algos["hunters"].imitation_weight == 2.0
