"""Scripted policies, checked against the real env and an independent model of the rules.

``ReferenceGame`` below is a plain python/numpy re-implementation of docs/game.md#vehicles
(kinematics) and 2.6 (capture, collision, escape, timeout), written from the
spec and used only here: the env's games are replayed in it (same actions,
same start) and must give the same states and the same outcome at the same
step; and the claims about the scripted policies are checked both in the env
and in the reference game, closed-loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase

from rcmac.envs import AUVHuntEnv, Outcome
from rcmac.policies import (
    InterceptHunters,
    JointPolicy,
    PotentialFieldEvader,
    PurePursuitHunters,
    StraightToTargetEvader,
    VehicleLimits,
    make_scripted_policy,
    steer,
)
from rcmac.policies.scripted import direction_command, drop_into_wall, intercept_time

# docs/game.md#scenarios, copied from the table (not imported from the package)
STARTS = {
    "A": [(200, 100, 80)],
    "B": [(200, 100, 80), (50, 200, 80), (100, 450, 60), (450, 450, 40)],
    "C": [(200, 100, 80), (50, 200, 80), (450, 450, 40), (100, 450, 60), (100, 100, 100),
          (300, 450, 140)],
}
HUNTER_V = {"A": 2.7, "B": 2.6, "C": 2.6}
EVADER_START = (350, 55, 65)
TARGET = (100.0, 502.0, 175.0)


# ---------------------------------------------------------------- reference model
class ReferenceGame:
    """One game of docs/game.md#vehicles and #outcomes in plain python floats (float64), one vehicle at a time."""

    BOX = (500.0, 500.0, 200.0)
    SCALE = (0.5, 0.3, math.pi / 6)  # du_max, dw_max, dpsi_max
    W_MAX = 1.0

    def __init__(self, eta0, hunter_v, evader_v=2.5, max_steps=1024):
        self.eta = [list(map(float, e)) for e in eta0]  # hunters first, evader last
        self.n = len(self.eta) - 1
        self.v_max = [hunter_v] * self.n + [evader_v]
        self.max_steps = max_steps
        self.t = 0

    @staticmethod
    def _wrap(a):
        a = math.fmod(a + math.pi, 2 * math.pi)
        if a < 0:
            a += 2 * math.pi
        a -= math.pi
        return a + 2 * math.pi if a <= -math.pi else a

    def _move(self, eta, action, v_max):
        x, y, z, psi, u, w, _ = eta
        du, dw, dpsi = (max(-1.0, min(1.0, float(a))) * s for a, s in zip(action, self.SCALE, strict=True))
        u, w = u + du, w + dw
        psi = self._wrap(psi + dpsi)
        r = dpsi  # dt = 1
        u = min(max(u, 0.0), v_max)
        w = min(max(w, -self.W_MAX), self.W_MAX)
        speed = math.hypot(u, w)
        if speed > v_max:
            u, w = u * v_max / speed, w * v_max / speed
        x, y, z = x + u * math.cos(psi), y + u * math.sin(psi), z + w
        x, y, z = (min(max(c, 0.0), hi) for c, hi in zip((x, y, z), self.BOX, strict=True))
        return [x, y, z, psi, u, w, r]

    @staticmethod
    def closest(a0, a1, b0, b1):
        """Closest distance of two points moving linearly over the step."""
        d0 = np.subtract(a0, b0)
        dv = np.subtract(a1, b1) - d0
        vv = float(dv @ dv)
        t = 0.0 if vv < 1e-12 else min(1.0, max(0.0, -float(d0 @ dv) / vv))
        return float(np.linalg.norm(d0 + t * dv))

    def step(self, actions) -> int:
        old = [e[:3] for e in self.eta]
        self.eta = [self._move(e, a, v) for e, a, v in zip(self.eta, actions, self.v_max, strict=True)]
        self.t += 1
        new = [e[:3] for e in self.eta]
        ev0, ev1 = old[-1], new[-1]
        dist = [math.dist(h, ev1) for h in new[:-1]]
        centroid = np.mean(new[:-1], axis=0)
        contact = min(self.closest(old[i], new[i], ev0, ev1) for i in range(self.n)) < 1.0
        if self.n == 1:
            captured = contact
        else:
            captured = (math.dist(centroid, ev1) < 5.0 and max(dist) < 10.0 and contact)
        collided = any(self.closest(old[i], new[i], old[j], new[j]) < 1.0
                       for i in range(self.n) for j in range(i + 1, self.n))
        if captured:
            return int(Outcome.CAPTURED)
        if collided:
            return int(Outcome.COLLISION)
        if math.dist(ev1, TARGET) <= 5.0:
            return int(Outcome.ESCAPED)
        if self.t >= self.max_steps:
            return int(Outcome.TIMEOUT)
        return int(Outcome.RUNNING)

    def as_tensordict(self) -> TensorDict:
        eta = torch.tensor(self.eta, dtype=torch.float32)
        return TensorDict({"hunters": {"eta": eta[None, : self.n]},
                           "evader": {"eta": eta[None, self.n:]}}, batch_size=[1])


def reference_start(scen):
    """The docs/game.md#scenarios start state: hunters face the evader, the evader faces T, at rest."""
    ex, ey, ez = EVADER_START
    eta = [[x, y, z, math.atan2(ey - y, ex - x), 0, 0, 0] for x, y, z in STARTS[scen]]
    eta.append([ex, ey, ez, math.atan2(TARGET[1] - ey, TARGET[0] - ex), 0, 0, 0])
    return eta


def play_reference(scen, policy, max_steps=1024):
    """Closed loop: the torch policy drives the reference game; returns (outcome, steps)."""
    game = ReferenceGame(reference_start(scen), HUNTER_V[scen], max_steps=max_steps)
    with torch.no_grad():
        while True:
            td = policy(game.as_tensordict())
            act = torch.cat((td["hunters", "action"][0], td["evader", "action"][0])).double()
            out = game.step(act.numpy())
            if out != int(Outcome.RUNNING):
                return out, game.t


def play_env(env, policy):
    """One rollout until the (single) game ends: (rollout, outcome, steps)."""
    with torch.no_grad():
        td = env.rollout(env.game.max_steps, policy)
    out = td["next", "outcome"][0, :, 0]
    ended = (out != 0).nonzero()
    assert len(ended), "the game did not end"
    t = int(ended[0])
    return td, int(out[t]), t + 1


# ---------------------------------------------------------------- steering pieces
def test_steer_respects_limits_and_turns_the_short_way():
    lim = VehicleLimits(v_max=2.5)
    eta = torch.tensor([[0, 0, 0, 3.0, 1.0, 0.0, 0], [0, 0, 0, 0.0, 0.0, 0.5, 0]])
    a = steer(eta, torch.tensor([-3.0, 0.1]), torch.tensor([2.5, 0.2]),
              torch.tensor([0.0, 0.5]), lim)
    assert a.shape == (2, 3) and a.abs().max() <= 1
    # 3.0 -> -3.0 is 0.28 rad the short way (across pi): positive turn, not clipped
    assert a[0, 2] == pytest.approx((2 * math.pi - 6.0) / (math.pi / 6), rel=1e-5)
    assert a[0, 0] == 1.0  # needs +1.5 m/s, at most +0.5 a step
    assert a[1].tolist() == pytest.approx([0.4, 0.0, 0.1 / (math.pi / 6)], rel=1e-5)


def test_direction_command_keeps_total_speed_and_vertical_limits():
    lim = VehicleLimits(v_max=2.6)
    d = torch.tensor([[1.0, 0, 0], [1.0, 1.0, 5.0], [0.0, 0.0, -50.0], [3.0, 0.0, 0.01]])
    psi, u, w = direction_command(d, 2.6, lim)
    assert torch.allclose(torch.sqrt(u * u + w * w), torch.full((4,), 2.6))
    assert (w.abs() <= lim.w_max + 1e-6).all()
    assert psi[1] == pytest.approx(math.pi / 4)
    assert w[2] == pytest.approx(-1.0)  # straight down: as fast as allowed
    assert w[3] < math.sqrt(2 * 0.3 * 0.01) + 1e-6  # will not overshoot a 1 cm gap


def test_intercept_time_solves_the_meeting_equation():
    g = torch.Generator().manual_seed(0)
    rel = torch.randn(256, 3, generator=g) * 50
    vel = torch.randn(256, 3, generator=g)
    s = 2.6
    t = intercept_time(rel, vel, s)
    ok = torch.isfinite(t)
    faster = vel.norm(dim=-1) < s
    assert ok[faster].all()  # a faster pursuer always meets
    miss = (rel[ok] + vel[ok] * t[ok, None]).norm(dim=-1) - s * t[ok]
    assert miss.abs().max() < 1e-3
    # a faster target moving straight away cannot be met
    assert torch.isinf(intercept_time(torch.tensor([10.0, 0, 0]), torch.tensor([3.0, 0, 0]), s))


def test_drop_into_wall_only_drops_pushes_into_touched_walls():
    box = torch.tensor([500.0, 500.0, 200.0])
    pos = torch.tensor([[0.0, 250.0, 200.0], [250.0, 250.0, 100.0]])
    vec = torch.tensor([[-1.0, 1.0, 1.0], [-1.0, 1.0, 1.0]])
    out = drop_into_wall(vec, pos, box, 0.0)
    assert out.tolist() == [[0.0, 1.0, 0.0], [-1.0, 1.0, 1.0]]


# ------------------------------------------------------------------- policies
def _random_state(B, n_h, seed=0):
    g = torch.Generator().manual_seed(seed)
    def one(n, v):
        pos = torch.rand(B, n, 3, generator=g) * torch.tensor([500.0, 500.0, 200.0])
        psi = (torch.rand(B, n, 1, generator=g) * 2 - 1) * math.pi
        u = torch.rand(B, n, 1, generator=g) * v * 0.8
        w = (torch.rand(B, n, 1, generator=g) * 2 - 1) * 0.5
        return torch.cat((pos, psi, u, w, torch.zeros(B, n, 1)), -1)
    return TensorDict({"hunters": {"eta": one(n_h, 2.6)}, "evader": {"eta": one(1, 2.5)}},
                      batch_size=[B])


@pytest.mark.parametrize("cls", [StraightToTargetEvader, PotentialFieldEvader,
                                 PurePursuitHunters, InterceptHunters])
def test_policies_are_batched_bounded_tensordict_modules(cls):
    pol = cls()
    assert isinstance(pol, TensorDictModuleBase)
    td = pol(_random_state(64, 4))
    n = 1 if cls.group == "evader" else 4
    a = td[cls.group, "action"]
    assert a.shape == (64, n, 3) and torch.isfinite(a).all() and a.abs().max() <= 1
    # extra leading dims (e.g. [B, T]) work too
    td2 = _random_state(12, 4).reshape(3, 4)
    assert pol(td2)[cls.group, "action"].shape == (3, 4, n, 3)


def test_potential_field_evader_turns_away_from_a_hunter_ahead():
    lim = VehicleLimits(v_max=2.5)
    evader = torch.tensor([[[100.0, 100.0, 100.0, math.pi / 2, 2.0, 0.0, 0.0]]])  # facing +y
    t = (100.0, 400.0, 100.0)  # T straight ahead
    hunters = torch.tensor([[[97.0, 110.0, 100.0, 0.0, 0.0, 0.0, 0.0]]])  # ahead, a bit left
    td = TensorDict({"hunters": {"eta": hunters}, "evader": {"eta": evader}}, batch_size=[1])
    a = PotentialFieldEvader(lim, target=t)(td.clone())["evader", "action"][0, 0]
    assert a[2] < -0.9  # hard right turn, away from the hunter on the left
    far = td.clone()
    far["hunters", "eta"][..., 1] = 300.0  # hunter beyond the radius: straight at T
    a_far = PotentialFieldEvader(lim, target=t)(far)["evader", "action"][0, 0]
    a_str = StraightToTargetEvader(lim, target=t)(far)["evader", "action"][0, 0]
    assert torch.allclose(a_far, a_str)


def test_intercept_aims_ahead_of_a_crossing_evader_and_inside_the_box():
    pol = InterceptHunters(VehicleLimits(v_max=2.6))
    hunters = torch.tensor([[[250.0, 100.0, 100.0, 0.0, 0.0, 0.0, 0.0]]])
    evader = torch.tensor([[[200.0, 200.0, 100.0, 0.0, 2.5, 0.0, 0.0]]])  # moving +x
    aim = pol.aim_points(hunters, evader)[0, 0]
    assert float(aim[0]) > 250.0 and float(aim[1]) == pytest.approx(200.0)
    t = (float(aim[0]) - 200.0) / 2.5  # the hunter reaches the aim point when the evader does
    assert float((aim - hunters[0, 0, :3]).norm()) == pytest.approx(2.6 * t, rel=1e-4)
    # an evader on the x = 500 wall heading into it: the hunter aims at the evader itself
    evader_wall = torch.tensor([[[500.0, 200.0, 100.0, 0.0, 2.5, 0.0, 0.0]]])
    aim = pol.aim_points(hunters, evader_wall)[0, 0]
    assert aim.tolist() == pytest.approx([500.0, 200.0, 100.0])


def test_joint_policy_combines_groups_and_checks_keys():
    joint = JointPolicy({"hunters": PurePursuitHunters(), "evader": StraightToTargetEvader()})
    assert ("hunters", "action") in joint.out_keys and ("evader", "action") in joint.out_keys
    td = joint(_random_state(5, 2))
    assert td["hunters", "action"].shape == (5, 2, 3) and td["evader", "action"].shape == (5, 1, 3)
    with pytest.raises(ValueError, match="does not write"):
        JointPolicy({"hunters": StraightToTargetEvader()})
    with pytest.raises(ValueError, match="unknown scripted policy"):
        make_scripted_policy(AUVHuntEnv("A"), "chase")


def test_from_env_takes_the_env_limits():
    env = AUVHuntEnv("A", du_max=0.25, target=(10.0, 502.0, 100.0))
    pol = make_scripted_policy(env, "pursuit", "straight")
    assert pol.policies["hunters"].limits.v_max == 2.7
    assert pol.policies["hunters"].limits.du_max == 0.25
    assert pol.policies["evader"].target.tolist() == [10.0, 502.0, 100.0]


def test_policies_run_in_rollout_and_collector():
    from torchrl.collectors import Collector

    env = AUVHuntEnv("B", num_envs=8, start_jitter=5.0, seed=3)
    policy = make_scripted_policy(env, "intercept", "potential")
    with torch.no_grad():
        td = env.rollout(20, policy)
    assert td.shape == (8, 20)
    assert td["hunters", "action"].abs().max() <= 1
    collector = Collector(env, policy, frames_per_batch=8 * 16, total_frames=8 * 32,
                          auto_register_policy_transforms=False)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2
    batch = batches[0]
    assert batch["hunters", "action"].shape[-2:] == (4, 3)
    # the stored actions are the policy's actions on the stored states
    again = policy(batch.select(("hunters", "eta"), ("evader", "eta")).clone())
    assert torch.allclose(again["hunters", "action"], batch["hunters", "action"], atol=1e-6)


def test_straight_evader_escapes_from_idle_hunters():
    class Idle(TensorDictModuleBase):
        in_keys, out_keys = [("hunters", "eta")], [("hunters", "action")]

        def forward(self, td):
            td["hunters", "action"] = torch.zeros_like(td["hunters", "eta"][..., :3])
            return td

    env = AUVHuntEnv("A")
    policy = JointPolicy({"hunters": Idle(), "evader": StraightToTargetEvader.from_env(env)})
    _, outcome, steps = play_env(env, policy)
    length = math.dist(EVADER_START, TARGET) - 5.0
    assert outcome == Outcome.ESCAPED
    # full speed after a 5-step ramp: the straight line at 2.5 m/s plus a few steps
    assert length / 2.5 <= steps <= length / 2.5 + 8


# ----------------------------------------------- the env against the reference game
REPLAYS = [  # scenario, hunters, evader, start jitter, max_steps (the last two end in a timeout)
    ("A", "pursuit", "straight", 0.0, 300), ("B", "intercept", "straight", 0.0, 300),
    ("C", "pursuit", "potential", 10.0, 120), ("B", "intercept", "potential", 10.0, 120),
]


@pytest.mark.parametrize("scen,hunters,evader,jitter,max_steps", REPLAYS)
def test_env_games_replay_identically_in_the_reference_game(scen, hunters, evader, jitter,
                                                            max_steps):
    env = AUVHuntEnv(scen, start_jitter=jitter, seed=7, max_steps=max_steps)
    td, outcome, steps = play_env(env, make_scripted_policy(env, hunters, evader))
    eta0 = torch.cat((td["hunters", "eta"][0, 0], td["evader", "eta"][0, 0])).double()
    if jitter == 0:
        assert eta0.numpy() == pytest.approx(np.array(reference_start(scen)), abs=1e-4)
    game = ReferenceGame(eta0.numpy(), HUNTER_V[scen], max_steps=max_steps)
    actions = torch.cat((td["hunters", "action"][0], td["evader", "action"][0]), dim=1).double()
    env_eta = torch.cat((td["next", "hunters", "eta"][0], td["next", "evader", "eta"][0]), 1)
    for t in range(steps):
        ref_out = game.step(actions[t].numpy())
        np.testing.assert_allclose(np.array(game.eta)[:, :3], env_eta[t, :, :3].double(),
                                   atol=2e-2, err_msg=f"positions differ at step {t + 1}")
        np.testing.assert_allclose(np.array(game.eta)[:, 3:], env_eta[t, :, 3:].double(),
                                   atol=1e-4, err_msg=f"psi/u/w/r differ at step {t + 1}")
        expected = outcome if t == steps - 1 else int(Outcome.RUNNING)
        assert ref_out == expected, f"step {t + 1}: reference {ref_out}, env {expected}"


# ------------------------------------------------------- the claims of the issue
CLAIMS = [  # pure pursuit catches a straight evader in A, loses it in B and C; intercept always
    ("A", "pursuit", Outcome.CAPTURED), ("B", "pursuit", Outcome.ESCAPED),
    ("C", "pursuit", Outcome.ESCAPED), ("A", "intercept", Outcome.CAPTURED),
    ("B", "intercept", Outcome.CAPTURED), ("C", "intercept", Outcome.CAPTURED),
]


@pytest.mark.parametrize("scen,hunters,expected", CLAIMS)
def test_claims_hold_in_the_env_and_in_the_reference_game(scen, hunters, expected):
    env = AUVHuntEnv(scen)
    policy = make_scripted_policy(env, hunters, "straight")
    _, env_out, env_steps = play_env(env, policy)
    ref_out, ref_steps = play_reference(scen, policy)
    assert Outcome(env_out) == expected
    assert Outcome(ref_out) == expected
    # Closed loop, the float32 env and the float64 reference drift apart; in B and C the
    # moment all hunters are close enough at once is sensitive to it (rounding the reference
    # to float32 every step brings B/C to within one step). The open-loop replay test above
    # checks exact agreement; here the outcome is the claim, and the length must be close.
    assert abs(env_steps - ref_steps) <= max(2, 0.05 * env_steps)


def test_claims_hold_across_start_jitter():
    """With +-10 m start jitter: pursuit never catches the straight evader in B or C,
    intercept catches it in most games (bench/scripted_baselines.py has 500-game rates)."""
    rates = {}
    for scen in ("B", "C"):
        for hunters in ("pursuit", "intercept"):
            env = AUVHuntEnv(scen, num_envs=24, start_jitter=10.0, seed=11, max_steps=240)
            with torch.no_grad():
                td = env.rollout(240, make_scripted_policy(env, hunters, "straight"),
                                 break_when_any_done=False)
            out = td["next", "outcome"][..., 0]
            first = out.gather(1, (out != 0).long().argmax(1, keepdim=True))[:, 0]
            rates[scen, hunters] = float((first == int(Outcome.CAPTURED)).float().mean())
    assert rates["B", "pursuit"] == 0 and rates["C", "pursuit"] == 0, rates
    assert rates["B", "intercept"] >= 0.7 and rates["C", "intercept"] >= 0.6, rates


def test_the_lookahead_hunter_intercepts_far_off_and_catches_the_evasive_evader_in_a():
    # docs/baselines.md#lookahead: farther than its radius it is the intercept hunter; near
    # the evader it plans against the evasive rule, which the intercept cannot catch in A
    from rcmac.evaluation.evaluate import play_test_episodes
    from rcmac.policies import SCRIPTED_POLICIES, EvasiveEvader, LookaheadHunters

    env = AUVHuntEnv("B", num_envs=4, seed=0, start_jitter=10.0)
    td = env.reset()
    far = LookaheadHunters.from_env(env)(td.clone())["hunters", "action"]
    torch.testing.assert_close(far, InterceptHunters.from_env(env)(td.clone())["hunters", "action"])
    near = td.clone()
    near["evader", "eta"][..., :3] = near["hunters", "eta"][..., 1:2, :3] + 4.0  # by hunter 1
    plan = LookaheadHunters.from_env(env)(near.clone())["hunters", "action"]
    base = InterceptHunters.from_env(env)(near.clone())["hunters", "action"]
    assert set(plan[:, 1].flatten().tolist()) <= {-1.0, 0.0, 1.0}  # one of the 27 candidates
    torch.testing.assert_close(plan[:, [0, 2, 3]], base[:, [0, 2, 3]])  # the others: too far
    with pytest.raises(ValueError, match="steps"):
        LookaheadHunters(steps=0)
    with pytest.raises(ValueError, match="combine='min'"):
        LookaheadHunters(combine="min")
    # planning against several evaders: each candidate scored by its worst case
    both = LookaheadHunters.from_env(env, model=[EvasiveEvader.from_env(env),
                                                 StraightToTargetEvader.from_env(env)])
    assert [type(m).__name__ for m in both.models] == ["EvasiveEvader", "StraightToTargetEvader"]
    worst = both(near.clone())["hunters", "action"]
    assert set(worst[:, 1].flatten().tolist()) <= {-1.0, 0.0, 1.0}
    a = AUVHuntEnv("A", num_envs=1, seed=0)
    for name, caught in (("lookahead", True), ("intercept", False)):
        joint = JointPolicy({"hunters": SCRIPTED_POLICIES["hunters"][name].from_env(a),
                             "evader": EvasiveEvader.from_env(a)})
        (episode,), _ = play_test_episodes(a, joint, record=0)
        assert episode.captured == caught, name
