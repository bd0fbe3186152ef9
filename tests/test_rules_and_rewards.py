"""Every outcome and every reward term on constructed states (docs/game.md#outcomes, #rewards)."""

import math

import pytest
import torch

from rcmac.envs import AUVHuntEnv, Outcome
from rcmac.envs.rewards import hunter_term
from tests.helpers import act, eta_row, start_from

FAR_EVADER = eta_row(300, 300, 100)


def outcome_of(nxt):
    return int(nxt["outcome"][0, 0])


# ---------------------------------------------------------------- outcomes
def test_capture_needs_all_three_criteria():
    env = AUVHuntEnv("B", num_envs=1)
    e = eta_row(250, 250, 100)
    ring = [eta_row(250.5, 250, 100), eta_row(244, 250, 100), eta_row(250, 256, 100),
            eta_row(250, 244, 100)]
    nxt = act(env, start_from(env, ring, e))
    assert nxt["capture_contact"].item() and nxt["capture_ring"].item()
    assert nxt["capture_centroid"].item()
    assert outcome_of(nxt) == Outcome.CAPTURED
    assert nxt["terminated"].item() and nxt["done"].item() and not nxt["truncated"].item()
    assert nxt["hunters", "terminated"].all() and nxt["evader", "done"].all()

    # contact but one hunter outside the 10 m ring: not captured
    ring_broken = list(ring)
    ring_broken[3] = eta_row(250, 238, 100)
    nxt = act(env, start_from(env, ring_broken, e))
    assert nxt["capture_contact"].item() and not nxt["capture_ring"].item()
    assert outcome_of(nxt) == Outcome.RUNNING

    # ring and centroid but no contact: not captured
    no_contact = list(ring)
    no_contact[0] = eta_row(256, 250, 100)
    nxt = act(env, start_from(env, no_contact, e))
    assert nxt["capture_ring"].item() and nxt["capture_centroid"].item()
    assert not nxt["capture_contact"].item()
    assert outcome_of(nxt) == Outcome.RUNNING

    # everyone on one side: centroid far from the evader
    lopsided = [eta_row(250.5, 250, 100), eta_row(257, 250, 100), eta_row(257, 253, 100),
                eta_row(257, 247, 100)]
    nxt = act(env, start_from(env, lopsided, e))
    assert nxt["capture_contact"].item() and nxt["capture_ring"].item()
    assert not nxt["capture_centroid"].item()
    assert outcome_of(nxt) == Outcome.RUNNING


def test_contact_rule_captures_on_contact_alone():
    env = AUVHuntEnv("B", num_envs=1, capture_rule="contact")
    hunters = [eta_row(250.5, 250, 100), eta_row(50, 50, 50), eta_row(450, 50, 50),
               eta_row(50, 450, 50)]
    nxt = act(env, start_from(env, hunters, eta_row(250, 250, 100)))
    assert outcome_of(nxt) == Outcome.CAPTURED


def test_fast_pass_through_caught_only_by_closest_approach():
    # the hunter (2.7 m/s, +x) and the evader (2.5 m/s, -x) cross within 0.3 m mid-step;
    # both end-of-step and start-of-step distances exceed 1 m
    env = AUVHuntEnv("A", num_envs=1)
    td = start_from(env, [eta_row(100, 100, 50, psi=0.0, u=2.7)],
                    eta_row(101.5, 100.3, 50, psi=math.pi, u=2.5))
    nxt = act(env, td)
    end_gap = (nxt["hunters", "eta"][0, 0, :3] - nxt["evader", "eta"][0, 0, :3]).norm()
    assert end_gap > 1.0
    assert nxt["capture_contact"].item()
    assert outcome_of(nxt) == Outcome.CAPTURED
    # the same crossing 1.2 m apart is no contact
    td = start_from(env, [eta_row(100, 100, 50, psi=0.0, u=2.7)],
                    eta_row(101.5, 101.2, 50, psi=math.pi, u=2.5))
    assert outcome_of(act(env, td)) == Outcome.RUNNING


def test_collision_of_two_hunters_including_pass_through():
    env = AUVHuntEnv("B", num_envs=1)
    hunters = [eta_row(100, 100, 50), eta_row(100.5, 100, 50), eta_row(400, 400, 50),
               eta_row(400, 100, 50)]
    assert outcome_of(act(env, start_from(env, hunters, FAR_EVADER))) == Outcome.COLLISION
    crossing = [eta_row(100, 100, 50, psi=0.0, u=2.6), eta_row(102, 100.2, 50, psi=math.pi, u=2.6),
                eta_row(400, 400, 50), eta_row(400, 100, 50)]
    assert outcome_of(act(env, start_from(env, crossing, FAR_EVADER))) == Outcome.COLLISION


def test_escape_near_target():
    env = AUVHuntEnv("A", num_envs=1)
    nxt = act(env, start_from(env, [eta_row(300, 100, 50)], eta_row(100, 498, 175)))
    assert outcome_of(nxt) == Outcome.ESCAPED
    nxt = act(env, start_from(env, [eta_row(300, 100, 50)], eta_row(100, 490, 175)))
    assert outcome_of(nxt) == Outcome.RUNNING


def test_timeout_terminates_after_max_steps():
    env = AUVHuntEnv("A", num_envs=2, max_steps=3)
    td = env.reset()
    for k in range(3):
        td = act(env, td)
        expected = Outcome.TIMEOUT if k == 2 else Outcome.RUNNING
        assert (td["outcome"] == expected).all()
    assert td["terminated"].all() and not td["truncated"].any()


def test_outcome_priority_capture_beats_collision_and_escape():
    env = AUVHuntEnv("B", num_envs=1, capture_rule="contact", max_steps=1)
    # hunter 0 touches the evader, hunters 1 and 2 collide, the evader is at T, time is up
    hunters = [eta_row(100.5, 498, 175), eta_row(300, 300, 50), eta_row(300.5, 300, 50),
               eta_row(400, 100, 50)]
    nxt = act(env, start_from(env, hunters, eta_row(100, 498, 175)))
    assert outcome_of(nxt) == Outcome.CAPTURED
    hunters[0] = eta_row(50, 50, 50)
    assert outcome_of(act(env, start_from(env, hunters, eta_row(100, 498, 175)))) == \
        Outcome.COLLISION
    hunters[2] = eta_row(50, 400, 50)
    assert outcome_of(act(env, start_from(env, hunters, eta_row(100, 498, 175)))) == \
        Outcome.ESCAPED


# ----------------------------------------------------------------- rewards
def term_rewards(env, td, hunters=None, evader=None):
    nxt = act(env, td, hunters, evader)
    return nxt["hunters", "reward"][0, :, 0], nxt["evader", "reward"][0, 0, 0], nxt


def only(**weights):
    names = {"encircle": 0.0, "holding": 0.0, "hunting": 0.0, "finish": 0.0}
    names.update(weights)
    return {"hunter_terms": names, "evader_terms": {"evading": 0.0, "opposed": 0.0}}


def test_encircle_term():
    env = AUVHuntEnv("B", num_envs=1, reward=only(encircle=1.0))
    # centroid at (100, 100, 50); three hunters 6 m away, one 30 m away
    hunters = [eta_row(106, 100, 50), eta_row(94, 100, 50), eta_row(100, 127, 50),
               eta_row(100, 73, 50)]
    r, _, _ = term_rewards(env, start_from(env, hunters, FAR_EVADER))
    d = [math.dist(h[:3], (100, 100, 50)) for h in hunters]
    assert r.tolist() == [1.0 if di <= 10 else 0.0 for di in d]
    assert r.tolist() == [1.0, 1.0, 0.0, 0.0]


def test_holding_term():
    env = AUVHuntEnv("B", num_envs=1, reward=only(holding=1.0))
    hunters = [eta_row(100, 100, 50), eta_row(112, 100, 50), eta_row(300, 100, 50),
               eta_row(305, 100, 50)]
    r, _, _ = term_rewards(env, start_from(env, hunters, FAR_EVADER))
    assert r.tolist() == [-0.5, -0.5, -1.0, -1.0]
    spread = [eta_row(100, 100, 50), eta_row(120, 100, 50), eta_row(300, 100, 50),
              eta_row(300, 115, 50)]
    r, _, _ = term_rewards(env, start_from(env, spread, FAR_EVADER))
    assert r.tolist() == [0.0, 0.0, -0.5, -0.5]  # 15 m is inside [10, 15]
    single = AUVHuntEnv("A", num_envs=1, reward=only(holding=1.0))
    r, _, _ = term_rewards(single, start_from(single, [eta_row(1, 1, 1)], FAR_EVADER))
    assert r.tolist() == [0.0]


def test_hunting_term_cases():
    env = AUVHuntEnv("B", num_envs=1, reward=only(hunting=1.0))
    e = eta_row(250, 250, 100)
    # hunter 0 drives at the evader (closer: 2); hunters 1-3 drive away, but the centroid
    # does not move closer; hunter 3 turns -> all away
    hunters = [eta_row(200, 250, 100, psi=0.0, u=2.0), eta_row(300, 250, 100, psi=0.0, u=2.0),
               eta_row(250, 200, 100, psi=-math.pi / 2, u=2.0),
               eta_row(250, 300, 100, psi=math.pi / 2, u=2.0)]
    r, _, _ = term_rewards(env, start_from(env, hunters, e))
    assert r.tolist() == [2.0, -1.0, -1.0, -1.0]
    # hunter 1 drifts away while the team closes in: the centroid gets closer, so 1
    line = [eta_row(200, 250, 100, psi=0.0, u=2.6), eta_row(300, 250, 100, psi=0.0, u=0.5),
            eta_row(150, 250, 100, psi=0.0, u=2.6), eta_row(100, 250, 100, psi=0.0, u=2.6)]
    r, _, _ = term_rewards(env, start_from(env, line, e))
    assert r.tolist() == [2.0, 1.0, 2.0, 2.0]
    # an undetected evader (beyond detect_radius) gives 0
    env20 = AUVHuntEnv("B", num_envs=1, reward={**only(hunting=1.0), "detect_radius": 20.0})
    r, _, _ = term_rewards(env20, start_from(env20, line, e))
    assert r.tolist() == [0.0, 0.0, 0.0, 0.0]


def test_finish_term_on_capture_and_failure():
    env = AUVHuntEnv("A", num_envs=1, reward=only(finish=1.0), max_steps=2)
    r, _, nxt = term_rewards(env, start_from(env, [eta_row(250.5, 250, 100)],
                                             eta_row(250, 250, 100)))
    assert outcome_of(nxt) == Outcome.CAPTURED and r.tolist() == [100.0]
    td = start_from(env, [eta_row(50, 50, 50)], FAR_EVADER)
    r, _, nxt = term_rewards(env, td)
    assert r.tolist() == [0.0]
    r, _, nxt = term_rewards(env, nxt)
    assert outcome_of(nxt) == Outcome.TIMEOUT and r.tolist() == [-100.0]


def test_evader_reward_is_evading_minus_hunter_mean():
    env = AUVHuntEnv("B", num_envs=1)
    td = env.reset()
    nxt = act(env, td, hunters=[1.0, 0.0, 0.0], evader=[1.0, 0.0, 0.0])
    r_h = nxt["hunters", "reward"][0, :, 0]
    r_e = nxt["evader", "reward"][0, 0, 0]
    evading = 2.0  # the evader starts facing T and accelerates towards it
    assert r_e.item() == pytest.approx(evading - r_h.mean().item(), abs=1e-5)
    # eq. (30) is zero-sum apart from r_evading
    env0 = AUVHuntEnv("B", num_envs=1, reward={"evader_terms": {"opposed": 1.0}})
    nxt = act(env0, env0.reset())
    assert nxt["evader", "reward"].item() == pytest.approx(-nxt["hunters", "reward"].mean().item())


def test_evading_term_follows_distance_to_target():
    env = AUVHuntEnv("A", num_envs=1, reward={**only(), "evader_terms": {"evading": 1.0}})
    towards = start_from(env, [eta_row(50, 50, 50)], eta_row(100, 400, 175, psi=math.pi / 2,
                                                            u=1.0))
    assert term_rewards(env, towards)[1].item() == 2.0
    away = start_from(env, [eta_row(50, 50, 50)], eta_row(100, 400, 175, psi=-math.pi / 2, u=1.0))
    assert term_rewards(env, away)[1].item() == -1.0


def test_terms_reweighted_and_added_from_config():
    @hunter_term("test_depth_bonus")
    def depth_bonus(ctx):
        return (ctx.geo.hunter_pos[2] > 100).to(ctx.geo.dist.dtype)

    env = AUVHuntEnv("B", num_envs=1, reward=only(test_depth_bonus=0.25))
    hunters = [eta_row(100, 100, 150), eta_row(300, 100, 50), eta_row(100, 300, 50),
               eta_row(300, 300, 120)]
    r, _, _ = term_rewards(env, start_from(env, hunters, FAR_EVADER))
    assert r.tolist() == [0.25, 0.0, 0.0, 0.25]
    env = AUVHuntEnv("B", num_envs=1, reward=only(
        **{"test_depth_bonus": 0.0, "tests.test_rules_and_rewards:half": 1.0}))
    r, _, _ = term_rewards(env, start_from(env, hunters, FAR_EVADER))
    assert r.tolist() == [0.5] * 4


def half(ctx):
    return torch.full_like(ctx.geo.dist, 0.5)


def test_unknown_reward_term_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown hunter reward term 'encirlce'"):
        AUVHuntEnv("A", reward={"hunter_terms": {"encirlce": 1.0}})


def test_zero_effort_miss_is_where_a_held_course_passes():
    from rcmac.envs.rules import zero_effort_miss

    r = torch.tensor([10.0, 3.0, 0.0]).view(3, 1, 1)  # the evader 10 m ahead, 3 m aside
    v = torch.tensor([-2.0, 0.0, 0.0]).view(3, 1, 1)  # coming straight at the hunter's line
    assert zero_effort_miss(r, v, 60.0).item() == pytest.approx(3.0)
    assert zero_effort_miss(r, -v, 60.0).item() == pytest.approx(r.norm().item())  # parting
    assert zero_effort_miss(r, v, 2.0).item() == pytest.approx(math.hypot(6.0, 3.0))  # horizon
    assert zero_effort_miss(r, 0 * v, 60.0).item() == pytest.approx(r.norm().item())  # still
