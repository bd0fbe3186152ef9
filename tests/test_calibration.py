"""Critic calibration (rcmac-calibrate): the critic's values beside the returns of played games,
by hunter-evader distance."""

import dataclasses
import json
import math
from pathlib import Path

import pytest
import torch

import rcmac
from rcmac.algorithms import build_algorithms
from rcmac.evaluation.calibration import (
    BANDS,
    critic_calibration,
    critic_inputs,
    discounted_returns,
    first_game_mask,
    main,
)
from rcmac.policies import make_scripted_policy
from rcmac.training.replay import group_transitions
from tests.conftest import TINY_RUN

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(games=4, steps=40, seed=1)  # the tiny run's games time out after 30 steps


@pytest.fixture(scope="module")
def masac_run(tmp_path_factory):
    """A tiny MASAC run whose critics learn rewards x 0.5."""
    return rcmac.train([*TINY_RUN, "algo=masac", "algo.hunters.reward_scale=0.5"],
                       run_dir=tmp_path_factory.mktemp("masac") / "run")


def test_discounted_returns_restart_at_each_game_end():
    reward = torch.tensor([[1.0, 2.0, 3.0, 4.0]])
    done = torch.tensor([[False, True, False, False]])
    g = discounted_returns(reward, done, 0.5)
    assert g.tolist() == [[1 + 0.5 * 2, 2.0, 3 + 0.5 * 4, 4.0]]
    alive, finished = first_game_mask(done)
    assert alive.tolist() == [[True, True, False, False]] and finished.tolist() == [True]


def test_result_structure_and_every_counted_step_in_one_band(tiny_run):
    res = critic_calibration(tiny_run.checkpoint, **SMALL)
    assert res["algorithm"] == "rcmac" and res["group"] == "hunters"
    assert res["band_edges"] == list(BANDS) and list(res["bands"]) == [
        "0-3", "3-10", "10-30", "30-100", "100-inf"]
    for cell in res["bands"].values():
        assert set(cell) == {"steps", "return_mean", "q_played_mean", "q_actor_mean",
                             "actor_above_played"}
        if cell["steps"]:
            assert all(math.isfinite(cell[k]) for k in cell)
            assert 0 <= cell["actor_above_played"] <= 1
    assert sum(res["outcomes"].values()) == SMALL["games"]
    assert res["outcomes"]["unfinished"] == 0
    # every first game times out at step 30: 30 counted steps each, all in some band
    assert res["alive_steps"] == SMALL["games"] * 30 == sum(
        c["steps"] for c in res["bands"].values())


def test_learned_players_and_the_evader_critic(tiny_run):
    res = critic_calibration(tiny_run.checkpoint, group="evader", hunters="learned",
                             evader="learned", **SMALL)
    assert res["algorithm"] == "rcmac"
    assert sum(c["steps"] for c in res["bands"].values()) == res["alive_steps"] > 0
    with pytest.raises(ValueError, match="'chase'"):
        critic_calibration(tiny_run.checkpoint, hunters="chase", **SMALL)


def test_return_and_q_match_a_hand_computation(masac_run):
    """The same games played again here; the return by a plain loop, Q by each twin critic."""
    res = critic_calibration(masac_run.checkpoint, **SMALL)
    assert res["algorithm"] == "masac" and res["reward_scale"] == 0.5
    run = rcmac.load(masac_run.checkpoint)
    algo = run.algorithms["hunters"]
    torch.manual_seed(SMALL["seed"])
    env = run.make_env(num_envs=SMALL["games"], seed=SMALL["seed"])
    env.scenario = dataclasses.replace(env.scenario, start_jitter=30.0)
    with torch.no_grad():
        roll = env.rollout(SMALL["steps"], make_scripted_policy(env, "intercept", "straight"),
                           break_when_any_done=False)
        batch = group_transitions(roll, "hunters", flatten=False)
        inputs = critic_inputs(roll, "hunters")  # the replay's layout of the critic's inputs
        for key in ["state", *(("hunters", k) for k in ("observation", "action",
                                                         "other_action"))]:
            assert torch.equal(inputs[key], batch[key]), key
        loss = algo.loss
        twins = []
        for k in range(2):
            with loss.qvalue_network_params[k].to_module(loss.qvalue_network):
                td = loss.qvalue_network(batch.select(*loss.qvalue_network.in_keys))
            twins.append(td.get(("hunters", "state_action_value")).squeeze(-1))
        q = torch.minimum(*twins)
    reward = roll["next", "hunters", "reward"].squeeze(-1)
    done = roll["next", "done"].squeeze(-1)
    dist = roll["nearest_distance"].squeeze(-1)
    checked = 0
    for label, lo, hi in [("30-100", 30, 100), ("100-inf", 100, math.inf)]:
        returns, values = [], []
        for e in range(SMALL["games"]):
            end = int(done[e].nonzero()[0])
            for t in range(end + 1):
                if lo <= dist[e, t] < hi:
                    for i in range(reward.shape[-1]):
                        returns.append(0.5 * sum(algo.cfg.gamma ** (k - t) * float(reward[e, k, i])
                                                 for k in range(t, end + 1)))
                        values.append(float(q[e, t, i]))
        cell = res["bands"][label]
        assert cell["steps"] * reward.shape[-1] == len(returns)
        if returns:
            assert cell["return_mean"] == pytest.approx(sum(returns) / len(returns), rel=1e-4)
            assert cell["q_played_mean"] == pytest.approx(sum(values) / len(values), rel=1e-4)
            checked += 1
    assert checked >= 1


@pytest.mark.parametrize("algo", ["rcmac", "masac", "maddpg"])
def test_critic_value_per_agent_and_game_step(algo):
    cfg = rcmac.compose([*TINY_RUN, f"algo={algo}"])
    env = rcmac.make_env("b", num_envs=3, overrides=["env.game.max_steps=30"])
    learner = build_algorithms(dict(cfg.algo), env, "cpu", warm_start=False)["hunters"]
    with torch.no_grad():
        roll = env.rollout(5, make_scripted_policy(env), break_when_any_done=False)
        batch = group_transitions(roll, "hunters", flatten=False)
        q = learner.critic_value(batch)
        actor = batch.clone(False)
        actor.set(("hunters", "action"), learner.deterministic_action(batch))
        q_actor = learner.critic_value(actor)
    assert q.shape == q_actor.shape == (3, 5, env.n_hunters)
    assert torch.isfinite(q).all() and not torch.equal(q, q_actor)
    assert torch.equal(batch["hunters", "action"], roll["hunters", "action"])  # untouched


def test_cli_prints_the_table_and_writes_json(tiny_run, tmp_path, capsys):
    out = tmp_path / "cal" / "calibration.json"
    assert main([str(tiny_run.run_dir), "--games", "4", "--steps", "40", "--jitter", "10",
                 "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "distance (m)" in text and "100-inf" in text and "Q played" in text
    data = json.loads(out.read_text())  # strict JSON: an empty band's means are null
    assert data["start_jitter"] == 10.0 and data["games"] == 4
    assert data["band_edges"][-1] is None
    assert data["alive_steps"] == sum(c["steps"] for c in data["bands"].values())


def test_cli_names_a_missing_checkpoint(tmp_path, capsys):
    missing = tmp_path / "no_such_run" / "final.pt"
    assert main([str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rcmac-calibrate: ") and str(missing) in err and "not found" in err


def test_the_command_is_declared():
    text = (ROOT / "pyproject.toml").read_text()
    assert '\nrcmac-calibrate = "rcmac.evaluation.calibration:main"\n' in text


def test_a_residual_learners_critic_reads_its_correction():
    # the learner's replay holds the correction r, so must the critic's inputs here: the
    # intercept hunters' own play is the correction 0 of a residual on the intercept
    cfg = rcmac.compose([*TINY_RUN, "algo=masac", "algo.hunters.residual=intercept"])
    env = rcmac.make_env("b", num_envs=3, overrides=["env.game.max_steps=30"])
    learner = build_algorithms(dict(cfg.algo), env, "cpu", warm_start=False)["hunters"]
    with torch.no_grad():
        roll = env.rollout(5, make_scripted_policy(env, "intercept", "straight"),
                           break_when_any_done=False)
        inputs = critic_inputs(roll, "hunters", learner.policy)
        played = critic_inputs(roll, "hunters")
    assert torch.equal(inputs["hunters", "action"], torch.zeros_like(played["hunters", "action"]))
    assert played["hunters", "action"].abs().max() > 0.1
    assert torch.equal(inputs["hunters", "other_action"], played["hunters", "other_action"])
    assert torch.equal(roll["hunters", "action"], played["hunters", "action"])  # untouched
