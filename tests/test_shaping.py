"""The training recipe's game-side options: potential-based shaping that telescopes, the
evader's outcome term, hunter separation, and the motion features in the observations."""

import math

import pytest
import torch

from rcmac.envs import AUVHuntEnv, Outcome
from rcmac.envs.params import RewardParams
from rcmac.envs.rewards import potential_difference
from rcmac.policies import make_scripted_policy

SHAPED = {"hunter_terms": {"closing": 1.0}, "evader_terms": {"escaping": 1.0}}


def test_potential_difference_is_zero_at_terminal_states():
    phi_prev, phi = torch.tensor([-3.0, -3.0]), torch.tensor([-2.0, -2.0])
    out = potential_difference(phi_prev, phi, torch.tensor([0, int(Outcome.TIMEOUT)]), 0.9)
    torch.testing.assert_close(out, torch.tensor([0.9 * -2.0 + 3.0, 3.0]))


@pytest.mark.parametrize("scenario,weights", [
    ("A", {}), ("B", {"closing_centroid": 1.0, "closing_farthest": 0.5}),
    # the zero-effort miss at the start (nobody moving yet) is the distance itself
    ("B", {"hunter_terms": {"intercepting": 1.0}, "intercept_gain": 2.0,
           "intercept_horizon": 30.0}),
    ("A", {"hunter_terms": {"intercepting": 1.0}, "intercept_gain": 2.0,
           "intercept_log_scale": 1.0}),
])
def test_shaping_telescopes_to_minus_the_start_potential(scenario, weights):
    # whatever the players do, the discounted sum of F over a game is -Phi(s_0)
    gamma = 0.97
    reward = {**SHAPED, "shaping_gamma": gamma, "closing_gain": 2.0, **weights}
    env = AUVHuntEnv(scenario, num_envs=6, seed=0, reward=reward, max_steps=60,
                     start_jitter=20.0)
    p = RewardParams(**reward)
    td = env.reset()
    h, e = td["hunters", "eta"][..., :3], td["evader", "eta"][..., :3]
    d = torch.linalg.vector_norm(h - e, dim=-1)  # [B, n]
    c = torch.linalg.vector_norm(h.mean(-2) - e[:, 0], dim=-1)
    D0 = d + p.closing_centroid * c.unsqueeze(-1) + p.closing_farthest * d.amax(-1, True)
    phi_h0 = -p.closing_gain / p.closing_scale * D0
    if p.intercept_log_scale is not None:  # (ZEM = d at the start: nobody is moving yet)
        phi_h0 = -p.intercept_gain * torch.log1p(d / p.intercept_log_scale)
    phi_e0 = -p.escaping_gain / p.closing_scale * torch.linalg.vector_norm(
        e[:, 0] - env.target, dim=-1)
    policy = make_scripted_policy(env, "pursuit", "potential")
    sums_h, sums_e = torch.zeros_like(d), torch.zeros(6)
    live, discount = torch.ones(6, dtype=torch.bool), torch.ones(6)
    torch.manual_seed(0)
    for t in range(60):
        td = policy(td)
        if t % 2:  # any play: scripted steps and random steps mixed
            td["hunters", "action"] = torch.rand(6, env.n_hunters, 3) * 2 - 1
        td = env.step(td)
        nxt = td["next"]
        sums_h += torch.where(live.unsqueeze(-1), discount.unsqueeze(-1)
                              * nxt["hunters", "reward"][..., 0], 0.0)
        sums_e += torch.where(live, discount * nxt["evader", "reward"][:, 0, 0], 0.0)
        discount = discount * gamma
        live &= ~nxt["done"][:, 0]
        td = env.step_mdp(td)
    assert not live.any()  # every game ended (the timeout at the latest)
    torch.testing.assert_close(sums_h, -phi_h0, atol=1e-3, rtol=1e-4)
    torch.testing.assert_close(sums_e, -phi_e0, atol=1e-3, rtol=1e-4)


def test_evader_outcome_and_separation_terms():
    reward = {"hunter_terms": {"separation": 1.0}, "evader_terms": {"outcome": 1.0},
              "evader_timeout": 7.0}
    env = AUVHuntEnv("B", num_envs=2, seed=0, reward=reward, max_steps=1)
    td = env.reset()
    eta = td["hunters", "eta"].clone()
    eta[1, 1, :3] = eta[1, 0, :3] + torch.tensor([2.0, 0.0, 0.0])  # two hunters 2 m apart
    td["hunters", "eta"] = eta
    td = env.reset(td, set_state=True)
    td["hunters", "action"] = torch.zeros(2, 4, 3)
    td["evader", "action"] = torch.zeros(2, 1, 3)
    nxt = env.step(td)["next"]
    assert nxt["outcome"].flatten().tolist() == [int(Outcome.TIMEOUT)] * 2
    torch.testing.assert_close(nxt["evader", "reward"].flatten(), torch.tensor([7.0, 7.0]))
    r = nxt["hunters", "reward"][..., 0]
    assert r[0].tolist() == [0.0] * 4 and r[1].tolist() == [-1.0, -1.0, 0.0, 0.0]


def test_motion_features_hold_relative_velocity_and_near_field():
    plain = AUVHuntEnv("B", num_envs=3, seed=0)
    env = AUVHuntEnv("B", num_envs=3, seed=0, game={"observe_velocity": True,
                                                    "near_field_radius": 50.0})
    nh = 4
    assert env.observation_spec["hunters", "observation"].shape[-1] == \
        plain.observation_spec["hunters", "observation"].shape[-1] + 4 * nh
    td = env.reset()
    td["hunters", "action"] = torch.ones(3, nh, 3)
    td["evader", "action"] = torch.ones(3, 1, 3)
    td = env.step_mdp(env.step(td))
    obs = td["hunters", "observation"]
    eta_h, eta_e = td["hunters", "eta"], td["evader", "eta"]

    def vel(eta):
        u, psi, w = eta[..., 4], eta[..., 3], eta[..., 5]
        return torch.stack((u * torch.cos(psi), u * torch.sin(psi), w), -1)

    # hunter 0's last other agent is the evader: its 8 features (4 + 3 + 1) come last
    block = obs[:, 0, 8 + 8 * (nh - 1): 8 + 8 * nh]
    expect_v = (vel(eta_e[:, 0]) - vel(eta_h[:, 0])) / 2.6  # the fastest vehicle: hunters
    torch.testing.assert_close(block[:, 4:7], expect_v)
    d = torch.linalg.vector_norm(eta_e[:, 0, :3] - eta_h[:, 0, :3], dim=-1)
    torch.testing.assert_close(block[:, 7], d.clamp(max=50.0) / 50.0)
    with pytest.raises(ValueError, match="near_field_radius"):
        AUVHuntEnv("A", num_envs=1, game={"near_field_radius": -1.0})
    assert not math.isnan(float(obs.sum()))


def test_shaping_that_keeps_the_last_potential_rewards_ending_close():
    phi_prev, phi = torch.tensor([-3.0]), torch.tensor([-2.0])
    done = torch.tensor([int(Outcome.CAPTURED)])
    kept = potential_difference(phi_prev, phi, done, 0.9, terminal_zero=False)
    torch.testing.assert_close(kept, torch.tensor([0.9 * -2.0 + 3.0]))
    assert float(kept) < float(potential_difference(phi_prev, phi, done, 0.9))


@pytest.mark.parametrize("scenario", ["a", "b"])
def test_the_recipe_pays_its_own_terms_and_none_of_the_papers(scenario):
    """``+preset=hunt`` composes onto env/default's term maps (Hydra merges maps): the game
    it builds must pay the outcome and potential terms only, not the paper's farmable dense
    terms beside them."""
    from rcmac.api import make_env

    env = make_env(scenario, overrides=["+preset=hunt"])
    hunters = {name for name, _, _ in env.reward_fn.hunter_terms}
    evader = {name for name, _, _ in env.reward_fn.evader_terms}
    assert hunters == {"closing", "intercepting", "separation", "finish"}
    assert evader == {"escaping", "outcome"}


def test_the_recipe_composes_with_a_scripted_opponent(tmp_path):
    """The fixed-opponent case: ``+preset=hunt`` sets learner keys (alpha_init,
    reward_scale, ...) for both groups, and a scripted evader, which has none, must still
    build; the learning hunters get the recipe's values."""
    from rcmac.algorithms import build_algorithms
    from rcmac.api import compose, make_env
    from rcmac.envs.config import to_plain

    cfg = compose(["+preset=[make_train,hunt]", "agent@algo.hunters=masac",
                   "agent@algo.evader=scripted", "algo.evader.policy=straight"])
    env = make_env("a", overrides=["+preset=hunt"])
    algos = build_algorithms(to_plain(cfg.algo), env, "cpu")
    assert algos["evader"].name == "scripted" and not algos["evader"].learns
    hunters = algos["hunters"].cfg
    assert (hunters.reward_scale, hunters.alpha_init, hunters.loss_function) == (0.05, 0.01, "l2")


def test_the_guided_preset_guides_the_hunters_to_the_end(tmp_path):
    """``+preset=guided`` with ``make train``'s: the hunters imitate the intercept with a floor
    of 2, the evader learns from its reward alone; ``rcmac_hunt`` scores both actors and
    bootstraps both critics at the others' actual actions."""
    from rcmac.api import compose
    from rcmac.training.trainer import Trainer

    cfg = compose(["+preset=[make_train,hunt,guided]", "algo=rcmac_hunt",
                   f"run_dir={tmp_path}", "env.num_envs=4", "train.max_frames=1000"])
    trainer = Trainer(cfg)
    assert set(trainer._imitate) == {"hunters"}
    trainer.counters["frames"] = 1000  # the end of the budget: the floor
    trainer._schedule_imitation()
    assert trainer.algos["hunters"].imitation_weight == 2.0
    for g in ("hunters", "evader"):
        assert trainer.algos[g].cfg.target_other_action == "buffer"
        assert trainer.algos[g].cfg.actor_other_action == "buffer"


def test_the_evader_guided_preset_pulls_the_evader_towards_the_evasive_guide(tmp_path):
    """``+preset=evader_guided`` (part of ``make train``): the evader imitates the scripted
    evasive evader, weight 10 falling to 5 at the end of the budget; the hunters imitate
    nothing."""
    from rcmac.api import compose
    from rcmac.training.trainer import Trainer

    cfg = compose(["+preset=[make_train,hunt,evader_guided]", "algo=rcmac_hunt",
                   f"run_dir={tmp_path}", "env.num_envs=4", "train.max_frames=1000"])
    trainer = Trainer(cfg)
    assert set(trainer._imitate) == {"evader"}
    trainer.counters["frames"] = 500  # half the budget: half way from 10 to 5
    trainer._schedule_imitation()
    assert trainer.algos["evader"].imitation_weight == pytest.approx(7.5)
    trainer.counters["frames"] = 1000
    trainer._schedule_imitation()
    assert trainer.algos["evader"].imitation_weight == pytest.approx(5.0)


def test_a_learner_whose_gamma_is_not_the_shaping_gamma_is_warned(tmp_path, recwarn):
    """The potential terms telescope under ``shaping_gamma`` alone: a hunter learning with
    another discount is told so, and how to fix it; the recipe's own settings are quiet."""
    from rcmac.training.trainer import Trainer
    from tests.test_training import compose_cfg

    Trainer(compose_cfg(tmp_path / "recipe", "+preset=hunt")).release_run_dir()
    assert not [w for w in recwarn if "shaping_gamma" in str(w.message)]
    with pytest.warns(UserWarning, match=r"algo.hunters.gamma=0.97 but env.reward.shaping_"
                                         r"gamma=0.99.*closing, intercepting"):
        Trainer(compose_cfg(tmp_path / "other", "+preset=hunt",
                            "algo.hunters.gamma=0.97")).release_run_dir()
