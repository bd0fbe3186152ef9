"""MASAC and MADDPG (docs/algorithm.md#baselines): built on torchrl's losses, centralised critics over both
groups, per-group choice from the command line, and the next-action plumbing."""

import json

import pytest
import torch
from tensordict import TensorDict

from rcmac.algorithms import GroupSpec, build_algorithm
from rcmac.checkpoint import load_checkpoint
from rcmac.cli import run_training
from rcmac.training.replay import NextOtherAction, NStepReturn, group_transitions
from tests.test_training import compose_cfg

GROUP = GroupSpec(group="hunters", n_agents=2, observation_dim=5, action_dim=3, state_dim=9,
                 group_sizes={"hunters": 2, "evader": 1})


def fake_batch(spec: GroupSpec, n: int = 16) -> TensorDict:
    g, k = spec.group, spec.n_agents
    per_agent = lambda d: torch.rand(n, k, d) * 2 - 1  # noqa: E731
    return TensorDict({
        g: TensorDict({"observation": per_agent(spec.observation_dim),
                       "action": per_agent(spec.action_dim),
                       "other_action": per_agent(spec.other_action_dim)}, [n, k]),
        "state": torch.randn(n, spec.state_dim),
        "next": TensorDict({
            g: TensorDict({"observation": per_agent(spec.observation_dim),
                           "other_action": per_agent(spec.other_action_dim),
                           "reward": torch.randn(n, k, 1),
                           "terminated": torch.zeros(n, k, 1, dtype=torch.bool),
                           "done": torch.zeros(n, k, 1, dtype=torch.bool)}, [n, k]),
            "state": torch.randn(n, spec.state_dim),
        }, [n]),
    }, [n])


@pytest.mark.parametrize("name", ["masac", "maddpg"])
def test_baseline_trains_evaluates_and_checkpoints(name, tmp_path):
    from rcmac.evaluation.evaluate import evaluate_checkpoint

    summary = run_training(compose_cfg(tmp_path, f"algo={name}", "eval.scripted_opponents=true",
                                       "eval.scripted_episodes=3"))
    assert summary["episodes"] == 6
    state = load_checkpoint(tmp_path / "checkpoints" / "final.pt")
    assert state["config"]["algo"]["hunters"]["name"] == name
    assert state["counters"]["updates"] > 0
    header = (tmp_path / "metrics" / "train.csv").read_text().splitlines()[0].split(",")
    assert "hunters/loss_actor" in header and "evader/loss_actor" in header
    if name == "maddpg":  # its approximate policies give the competitor-model curve (Fig. 13)
        assert "hunters/competitor_opponent_mse" in header
    s = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert s["players"] == {"hunters": name, "evader": name}
    # each learned team against every scripted opponent
    assert set(s["vs_scripted"]) == {"hunters_vs_straight", "hunters_vs_potential",
                                     "hunters_vs_evasive", "evader_vs_intercept",
                                     "evader_vs_pursuit", "evader_vs_lookahead"}
    vs = json.loads((tmp_path / "eval_vs_scripted" / "evader_vs_pursuit" / "summary.json")
                    .read_text())
    assert vs["episodes"] == 3 and vs["players"] == {"hunters": "pursuit", "evader": name}
    # a fresh instance loads the checkpoint (rcmac-eval)
    again = evaluate_checkpoint(tmp_path, episodes=3, out_dir=tmp_path / "again")
    assert again["players"] == {"hunters": name, "evader": name}
    # ... at the run's own test jitter, unless told another
    assert again["start_jitter"] == s["start_jitter"]
    wide = evaluate_checkpoint(tmp_path, episodes=3, out_dir=tmp_path / "wide", start_jitter=7.5)
    assert wide["start_jitter"] == 7.5


def test_groups_can_run_different_algorithms(tmp_path):
    cfg = compose_cfg(tmp_path, "agent@algo.evader=maddpg", "algo.evader.num_cells=[32,32]")
    assert cfg.algo.hunters.name == "rcmac" and cfg.algo.evader.name == "maddpg"
    run_training(cfg)
    s = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert s["players"] == {"hunters": "rcmac", "evader": "maddpg"}


@pytest.mark.parametrize("name", ["masac", "maddpg"])
def test_critic_sees_the_opponents_actions(name):
    algo = build_algorithm({"name": name, "num_cells": [16]}, GROUP, "cpu")
    td = fake_batch(GROUP).get("hunters").clone()
    td = TensorDict({"hunters": td, "state": torch.randn(16, 9)}, [16])
    critic = algo.loss.qvalue_network if name == "masac" else algo.loss.value_network
    params = (algo.loss.qvalue_network_params[0] if name == "masac"
              else algo.loss.value_network_params)
    with params.to_module(critic):
        q0 = critic(td.clone())["hunters", "state_action_value"]
        td["hunters", "other_action"][..., -3:] += 0.5  # the evader's slice of a_-i
        q1 = critic(td.clone())["hunters", "state_action_value"]
    assert not torch.allclose(q0, q1)


@pytest.mark.parametrize("name", ["masac", "maddpg"])
def test_each_loss_moves_only_its_own_network(name):
    algo = build_algorithm({"name": name, "num_cells": [16]}, GROUP, "cpu")
    batch = fake_batch(GROUP)
    if name == "maddpg":
        batch.set(("next", "hunters", "other_action"),
                  algo.inference.mean_action(batch["next", "hunters", "observation"]))
        out = {**dict(algo.loss(batch).items()), **dict(algo.inference(batch).items())}
        owner = {"loss_actor": "actor", "loss_value": "qvalue",
                 "loss_approx_policy": "approx_policy"}
    else:
        out = dict(algo.loss(batch).items())
        owner = {"loss_actor": "actor", "loss_qvalue": "qvalue", "loss_alpha": "alpha"}
    for loss_name, network in owner.items():
        for opt in algo.optimizers.values():
            opt.zero_grad(set_to_none=True)
        out[loss_name].backward(retain_graph=True)
        for other, params in algo._param_groups.items():
            touched = any(p.grad is not None and p.grad.abs().sum() > 0 for p in params)
            assert touched == (other == network), (loss_name, other)


def test_maddpg_target_uses_the_approximate_policies():
    algo = build_algorithm({"name": "maddpg", "num_cells": [16]}, GROUP, "cpu")
    batch = fake_batch(GROUP)
    algo.update(batch)
    # the stored next actions were replaced by the approximate policies' means (before the step)
    used = batch["next", "hunters", "other_action"]
    assert used.abs().max() < 1 and not torch.equal(used, fake_batch(GROUP)["next", "hunters",
                                                                             "other_action"])
    with pytest.raises(ValueError, match="exploration_sigma"):
        build_algorithm({"name": "maddpg", "exploration_sigma": -1.0}, GROUP, "cpu")


def collector_like_batch(num_envs=2, T=3, start=0, done_at=()):
    """Actions encode (env, time) so the next action of every step is known."""
    t = torch.arange(start, start + T, dtype=torch.float32)
    e = torch.arange(num_envs, dtype=torch.float32)[:, None]
    code = (10 * e + t)[..., None, None]  # [B, T, 1, 1]
    done = torch.zeros(num_envs, T, 1, dtype=torch.bool)
    for env, step in done_at:
        done[env, step - start] = True
    ones = lambda d: torch.ones(num_envs, T, 1, d)  # noqa: E731
    group = lambda n: TensorDict({  # noqa: E731
        "observation": torch.zeros(num_envs, T, n, 2), "action": code.expand(-1, -1, n, 3) + 0,
    }, [num_envs, T, n])
    nxt = TensorDict({
        "hunters": TensorDict({"observation": torch.zeros(num_envs, T, 1, 2),
                               "reward": ones(1), "terminated": ones(1).bool(),
                               "done": ones(1).bool()}, [num_envs, T, 1]),
        "evader": TensorDict({}, [num_envs, T, 1]),
        "state": torch.zeros(num_envs, T, 4), "done": done,
    }, [num_envs, T])
    return TensorDict({"hunters": group(1), "evader": group(1),
                       "state": torch.zeros(num_envs, T, 4), "next": nxt}, [num_envs, T])


def test_next_other_action_is_the_following_step_across_batches():
    lag = NextOtherAction("hunters")
    first = lag(group_transitions(collector_like_batch(start=0), "hunters", flatten=False))
    assert first.shape == (2 * 2,)  # the last step waits for the next batch
    second = lag(group_transitions(collector_like_batch(start=3, done_at=[(1, 4)]), "hunters",
                                   flatten=False))
    assert second.shape == (2 * 3,)
    for td in (first, second):
        now = td["hunters", "other_action"][:, 0, 0]  # the evader's action code
        nxt = td["next", "hunters", "other_action"][:, 0, 0]
        ended = td["next", "done"].view(-1)
        assert torch.equal(nxt[~ended], now[~ended] + 1)  # the same game's next step
        assert torch.equal(nxt[ended], now[ended])  # a game's last step repeats its action
    assert bool(second["next", "done"].any())  # the held step of batch 1 crossed over
    assert set(second["hunters", "other_action"][:, 0, 0].tolist()) >= {2.0, 12.0}


@pytest.mark.parametrize("name,default", [("rcmac", "l2"), ("masac", "smooth_l1"),
                                          ("maddpg", "l2")])
def test_the_critic_loss_function_reaches_each_loss(name, default):
    # each algorithm keeps its own default (RCMAC's eq. 11 is squared; torchrl's SACLoss is
    # Huber) and takes the config's choice
    assert build_algorithm({"name": name, "num_cells": [8]}, GROUP, "cpu").loss.loss_function \
        == default
    other = "l2" if default == "smooth_l1" else "smooth_l1"
    algo = build_algorithm({"name": name, "num_cells": [8], "loss_function": other}, GROUP, "cpu")
    assert algo.loss.loss_function == other
    with pytest.raises(ValueError, match="loss_function"):
        build_algorithm({"name": name, "loss_function": "l3"}, GROUP, "cpu")


def test_rcmac_with_the_buffers_next_action_asks_the_replay_for_it():
    plain = build_algorithm({"name": "rcmac", "num_cells": [8]}, GROUP, "cpu")
    actual = build_algorithm({"name": "rcmac", "num_cells": [8],
                              "target_other_action": "buffer"}, GROUP, "cpu")
    assert not plain.needs_next_other_action and actual.needs_next_other_action
    batch = fake_batch(GROUP)
    out = actual.update(batch)
    assert torch.isfinite(out["loss_qvalue"])


@pytest.mark.parametrize("name", ["masac", "maddpg", "rcmac"])
def test_reward_scale_is_the_same_update_as_scaled_rewards(name):
    """``algo.<group>.reward_scale=s``: one update on a batch is the update the same learner
    makes, unscaled, on the batch with its rewards times s (docs/training.md#reward-scale)."""
    batch = fake_batch(GROUP)
    batch.set(("hunters", "predicted_other_action"), batch["hunters", "other_action"].clone())
    scaled = batch.clone()
    scaled["next", "hunters", "reward"] = 100 * scaled["next", "hunters", "reward"] * 0.05

    def trained(scale, data):
        torch.manual_seed(0)
        algo = build_algorithm({"name": name, "reward_scale": scale, "num_cells": [16, 16],
                                "prior_window": None} if name == "rcmac" else
                               {"name": name, "reward_scale": scale, "num_cells": [16, 16]},
                               GROUP, "cpu")
        torch.manual_seed(1)
        algo.update(data)
        return algo.state_dict()

    batch["next", "hunters", "reward"] = 100 * batch["next", "hunters", "reward"]
    a, b = trained(0.05, batch.clone()), trained(1.0, scaled)
    for k in a:
        torch.testing.assert_close(a[k], b[k], msg=k)
    c = trained(1.0, batch.clone())
    assert any(not torch.allclose(a[k], c[k]) for k in a if a[k].is_floating_point())
    with pytest.raises(ValueError, match="reward_scale"):
        build_algorithm({"name": name, "reward_scale": 0.0}, GROUP, "cpu")


def _sequence(num_envs=2, T=10, done_at=(), seed=0):
    """Consecutive transitions whose rewards, next observations and states are known."""
    g = torch.Generator().manual_seed(seed)
    td = group_transitions(collector_like_batch(num_envs, T, done_at=done_at), "hunters",
                           flatten=False)
    td.set(("next", "hunters", "reward"), torch.randn(num_envs, T, 1, 1, generator=g))
    step = torch.arange(T, dtype=torch.float32).expand(num_envs, T)
    td.set(("next", "state"), step[..., None].expand(num_envs, T, 4) + 0)
    td.set(("next", "hunters", "terminated"), td["next", "done"][..., None] + 0 > 0)
    return td


def _n_step_by_hand(td, n, gamma):
    """Reward sums and the step whose "next" each transition takes, game by game."""
    r = td["next", "hunters", "reward"][..., 0, 0]
    done = td["next", "done"][..., 0]
    sums = torch.zeros(r.shape[0], r.shape[1] - n + 1)
    last = torch.zeros_like(sums)
    for e in range(r.shape[0]):
        for t in range(r.shape[1] - n + 1):
            total = 0.0
            for k in range(n):
                total += gamma ** k * float(r[e, t + k])
                if bool(done[e, t + k]) or k == n - 1:
                    last[e, t] = t + k
                    break
            sums[e, t] = total
    return sums, last


@pytest.mark.parametrize("n", [1, 3, 5])
def test_n_step_returns_sum_the_rewards_up_to_a_games_end(n):
    gamma = 0.9
    whole = _sequence(T=12, done_at=[(0, 4), (1, 9)])
    sums, last = _n_step_by_hand(whole, n, gamma)
    # in batches of 4 steps, the held steps crossing over: the same transitions as in one go
    nstep = NStepReturn("hunters", n, gamma)
    got = torch.cat([nstep(whole[:, i:i + 4]) for i in range(0, 12, 4)], dim=1)
    assert got.shape == (2, 12 - n + 1)
    torch.testing.assert_close(got["next", "hunters", "reward"][..., 0, 0], sums)
    torch.testing.assert_close(got["next", "state"][..., 0], last)  # s' of t+n-1 or the end
    ended = got["next", "hunters", "terminated"][..., 0, 0]
    # terminal exactly where the game ended within the n steps
    assert torch.equal(ended, whole["next", "done"][..., 0].gather(1, last.long()))
    assert bool(ended.any()) and not bool(ended.all())
    torch.testing.assert_close(got["hunters", "action"],
                               whole["hunters", "action"][:, :12 - n + 1])
    state = nstep.state_dict()  # the held steps survive a checkpoint
    again = NStepReturn("hunters", n, gamma)
    again.load_state_dict(state)
    assert (state is None) == (n == 1) and (n == 1 or again.state_dict().shape[1] == n - 1)


@pytest.mark.parametrize("name", ["rcmac", "masac", "maddpg"])
def test_n_step_learners_bootstrap_gamma_to_the_n(name):
    algo = build_algorithm({"name": name, "num_cells": [8], "gamma": 0.9, "n_step": 3},
                           GROUP, "cpu")
    loss = algo.loss
    gamma = loss.gamma if name == "rcmac" else loss.value_estimator.gamma
    assert float(gamma) == pytest.approx(0.9 ** 3)
    with pytest.raises(ValueError, match="n_step"):
        build_algorithm({"name": name, "n_step": 0}, GROUP, "cpu")


def test_a_training_run_stores_n_step_transitions_and_checkpoints_the_held_steps(tmp_path):
    from rcmac.checkpoint import load_checkpoint
    from rcmac.training.trainer import Trainer
    from tests.test_training import compose_cfg

    cfg = compose_cfg(tmp_path, "agent@algo.evader=masac", "algo.hunters.n_step=3",
                      "algo.evader.n_step=4")
    trainer = Trainer(cfg)
    trainer.train()
    envs, frames = cfg.env.num_envs, trainer.counters["frames"]
    # the hunters' (RCMAC, the target on rho) hold back 2 steps per game, MASAC's evader
    # 3 more and 1 for its next action
    assert len(trainer.buffers["hunters"]) == frames - 2 * envs
    assert len(trainer.buffers["evader"]) == frames - 4 * envs
    assert trainer.algos["evader"].loss.value_estimator.gamma == pytest.approx(
        cfg.algo.evader.gamma ** 4)
    held = load_checkpoint(tmp_path / "checkpoints" / "final.pt")["n_steps"]
    assert held["hunters"].shape[1] == 2 and held["evader"].shape[1] == 3
