"""Who plays in training games: per-game opponent draws from the configured shares, the
snapshot pool, schedules that stop one side, and the fixed-opponent panel with best.pt."""

import json
import math

import pytest
import torch

from rcmac.envs import AUVHuntEnv
from rcmac.evaluation.evaluate import play_test_episodes
from rcmac.evaluation.metrics import summarize
from rcmac.policies import EVADER_POLICIES, JointPolicy, MixturePolicy, make_scripted_policy
from rcmac.training.config import PlayConfig, TrainConfig
from rcmac.training.opponents import OpponentPool
from tests.test_training import compose_cfg


def _mixture(env, weights, seed=0):
    members = [EVADER_POLICIES[n].from_env(env) for n in ("straight", "potential", "evasive")]
    return MixturePolicy("evader", members, num_envs=env.num_envs, weights=weights,
                         generator=torch.Generator().manual_seed(seed))


def test_mixture_draws_the_configured_shares_and_keeps_each_games_member():
    env = AUVHuntEnv("A", num_envs=3000, seed=0, start_jitter=20.0)
    mix = _mixture(env, [0.5, 0.3, 0.2])
    td = env.reset()
    hunters = make_scripted_policy(env, "intercept", "straight").policies["hunters"]
    td = mix(hunters(td))
    counts = torch.bincount(mix.assignment, minlength=3).float() / env.num_envs
    for share, want in zip(counts.tolist(), [0.5, 0.3, 0.2], strict=True):
        assert abs(share - want) < 4 * (want * (1 - want) / env.num_envs) ** 0.5
    # each game's action is its own member's
    for k, name in enumerate(("straight", "potential", "evasive")):
        alone = EVADER_POLICIES[name].from_env(env)(td.clone())["evader", "action"]
        games = mix.assignment == k
        torch.testing.assert_close(td["evader", "action"][games], alone[games])
    first = mix.assignment.clone()
    td = env.step_mdp(env.step(td))
    mix(hunters(td))  # no game restarted: no member changes
    assert torch.equal(mix.assignment, first)


def test_mixture_redraws_only_games_that_start():
    env = AUVHuntEnv("A", num_envs=64, seed=0)
    mix = _mixture(env, [1.0, 0.0, 0.0])
    td = env.reset()
    mix(td)
    assert (mix.assignment == 0).all()
    mix.set_weights([0.0, 0.0, 1.0])
    td["step_count"][:10] = 0
    td["step_count"][10:] = 5
    mix(td)
    assert (mix.assignment[:10] == 2).all() and (mix.assignment[10:] == 0).all()
    with pytest.raises(ValueError, match="shares"):
        mix.set_weights([0.0, 0.0, 0.0])


def test_pool_fills_its_slots_and_round_trips_its_state():
    env = AUVHuntEnv("A", num_envs=16, seed=0)
    learner = EVADER_POLICIES["potential"].from_env(env)
    policies = {"hunters": make_scripted_policy(env).policies["hunters"], "evader": learner}
    play = {"evader": PlayConfig(current=0.5, pool=0.5, scripted={"straight": 0.0})}
    pool = OpponentPool(policies, play, env, pool_size=2, seed=0)
    group = pool.groups["evader"]
    assert group.policy.weights.tolist() == [1.0, 0.0, 0.0]  # empty pool: its share to current
    pool.snapshot()
    assert group.policy.weights.tolist() == [0.5, 0.5, 0.0]
    pool.snapshot()
    pool.snapshot()  # a ring of 2 slots: the newest two
    assert group.filled == 3 and group.policy.weights.tolist() == [0.5, 0.25, 0.25]
    JointPolicy({"hunters": policies["hunters"], "evader": pool.policy("evader", learner)})(
        env.reset())
    state = pool.state_dict()
    other = OpponentPool(policies, play, env, pool_size=2, seed=5)
    other.load_state_dict(state)
    assert torch.equal(other.groups["evader"].policy.assignment, group.policy.assignment)
    assert torch.equal(other.generator.get_state(), pool.generator.get_state())
    with pytest.raises(ValueError, match="unknown"):
        OpponentPool(policies, {"evader": PlayConfig(scripted={"teleport": 1.0})}, env,
                     pool_size=1, seed=0)


def test_play_and_schedule_configs_are_checked():
    with pytest.raises(ValueError, match="unknown key"):
        TrainConfig(play={"evader": {"curent": 1.0}})
    with pytest.raises(ValueError, match="shares are all 0"):
        TrainConfig(play={"evader": {"current": 0.0}})
    with pytest.raises(ValueError, match="finite number"):
        TrainConfig(play={"evader": {"current": float("nan")}})
    with pytest.raises(ValueError, match="freeze"):
        TrainConfig(freeze={"evader": 1.5})
    with pytest.raises(ValueError, match="never learn"):
        TrainConfig(freeze={"evader": 0.3}, learn_from={"evader": 0.5})


def test_freeze_stops_a_group_and_the_panel_keeps_best_and_leaves_the_rng(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=2048", "+train.freeze.evader=0.5",
                      "train.panel_episodes=2", "train.panel_jitters=[0.0]",
                      "+train.play.evader={current:0.5,scripted:{evasive:0.5}}",
                      "train.snapshot_every_batches=2")
    trainer = Trainer(cfg)
    assert trainer.learning_now() == ["hunters", "evader"]
    trainer.counters["frames"] = 1100
    assert trainer.learning_now() == ["hunters"]
    trainer.counters["frames"] = 0
    torch.manual_seed(3)
    expected = torch.rand(3)
    torch.manual_seed(3)
    logged = []  # what reaches wandb / TensorBoard (MetricsLogger.log_panel)
    trainer.logger.log_panel = lambda r, step: logged.append((step, r))
    results = trainer.panel()
    assert torch.equal(torch.rand(3), expected)  # the panel changed no training randomness
    assert set(results) >= {"hunters_vs_straight@0", "hunters_vs_evasive@0",
                            "evader_vs_intercept@0", "hunters_score", "evader_score"}
    # the panel's mean steps to capture per group, over the cells with a capture
    for g in ("hunters", "evader"):
        cells = [v for k, v in results.items() if k.startswith(f"{g}_vs_")]
        assert all(1 <= c["mean_steps"] <= cfg.env.game.max_steps for c in cells)
        steps = [c["mean_steps_to_capture"] for c in cells
                 if c["mean_steps_to_capture"] is not None]
        if steps:
            assert results[f"{g}_steps_to_capture"] == pytest.approx(sum(steps) / len(steps))
        else:
            assert math.isnan(results[f"{g}_steps_to_capture"])
    assert (trainer.run_dir / "checkpoints" / "best.pt").exists()
    row = json.loads((trainer.run_dir / "metrics" / "panel.jsonl").read_text().splitlines()[0])
    assert row["score"] == pytest.approx((results["hunters_score"] + results["evader_score"]) / 2)
    assert logged == [(0, {**results, "score": row["score"]})]
    summary = trainer.train()
    assert summary["batches"] >= 2
    snaps = sorted(p.name for p in (trainer.run_dir / "snapshots").iterdir())
    assert snaps and {s.split("_")[0] for s in snaps} == {"hunters", "evader"}


def test_best_pt_keeps_each_group_at_its_own_best_panel_and_survives_a_resume(tmp_path):
    # the hunters' best panel and the evader's need not come at the same moment: best.pt
    # holds each side's policy from its own best one
    from rcmac.checkpoint import load_resumable
    from rcmac.evaluation.loading import load_algorithms
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1024")
    trainer = Trainer(cfg)

    def panel(hunters, evader):
        return {"hunters_vs_straight@0": {"capture_rate": hunters}, "hunters_score": hunters,
                "evader_vs_intercept@0": {"capture_rate": 1 - evader}, "evader_score": evader}

    def first_weight(algos, g):
        return next(iter(algos[g].parameters())).detach().clone()

    def nudge():
        with torch.no_grad():
            for a in trainer.algos.values():
                for p in a.parameters():
                    p.add_(0.01)

    trainer._keep_best(panel(0.8, 0.1))  # both at their best: the first panel
    hunters_best = first_weight(trainer.algos, "hunters")
    nudge()
    trainer.counters["frames"] = 512
    trainer._keep_best(panel(0.3, 0.6))  # the hunters worse, the evader better
    evader_best = first_weight(trainer.algos, "evader")
    nudge()
    trainer._keep_best(panel(0.5, 0.2))  # neither improves: best.pt is left alone

    best = trainer.run_dir / "checkpoints" / "best.pt"
    _, algos, state = load_algorithms(best)
    torch.testing.assert_close(first_weight(algos, "hunters"), hunters_best)
    torch.testing.assert_close(first_weight(algos, "evader"), evader_best)
    assert state["at"]["hunters"]["frames"] == 0 and state["at"]["evader"]["frames"] == 512
    assert state["panel"]["hunters_score"] == 0.8 and state["panel"]["evader_score"] == 0.6

    # a resumed run carries on from the kept bests, not from scratch
    trainer.save("latest")
    again = Trainer(cfg, resume=load_resumable(tmp_path))
    assert again.best_panel["hunters"]["score"] == 0.8
    again._keep_best(panel(0.9, 0.5))  # only the hunters improve
    _, algos, state = load_algorithms(best)
    torch.testing.assert_close(first_weight(algos, "evader"), evader_best)
    assert state["panel"]["hunters_score"] == 0.9 and state["panel"]["evader_score"] == 0.6


def test_a_group_that_has_not_begun_to_learn_is_not_kept_as_best(tmp_path):
    # train.learn_from: the evader learns from half the budget on; before that its policy is
    # the untrained one, and its panel score then must not stand as its best
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1024", "+train.learn_from.evader=0.5")
    trainer = Trainer(cfg)
    trainer._keep_best({"hunters_score": 0.2, "evader_score": 0.9})
    assert "hunters" in trainer.best_panel and "evader" not in trainer.best_panel
    trainer.counters["frames"] = 512  # half the budget: the evader has begun
    trainer._keep_best({"hunters_score": 0.1, "evader_score": 0.3})
    assert trainer.best_panel["evader"]["score"] == 0.3
    assert trainer.best_panel["hunters"]["score"] == 0.2


def test_equal_panel_scores_keep_the_longer_surviving_evader_and_the_faster_hunters(tmp_path):
    # an evader caught in every panel game scores 0 at every panel: without a tie-break its
    # best.pt stayed at its first panel however much longer it came to last
    from rcmac.evaluation.loading import load_algorithms
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1024")
    trainer = Trainer(cfg)

    def panel(hunters_steps, evader_steps):
        return {"hunters_score": 0.5, "hunters_steps_to_capture": hunters_steps,
                "evader_score": 0.0, "evader_steps_to_capture": evader_steps}

    def first_weight(g):
        return next(iter(trainer.algos[g].parameters())).detach().clone()

    def nudge():
        with torch.no_grad():
            for a in trainer.algos.values():
                for p in a.parameters():
                    p.add_(0.01)

    trainer._keep_best(panel(200.0, 80.0))
    nudge()
    trainer._keep_best(panel(150.0, 70.0))  # the hunters faster, the evader caught sooner
    hunters_best = first_weight("hunters")
    nudge()
    trainer._keep_best(panel(180.0, 250.0))  # the evader lasts longer, the hunters slower
    evader_best = first_weight("evader")
    nudge()
    trainer._keep_best(panel(150.0, 250.0))  # a tie in both: the earlier bests stay
    assert trainer.best_panel["hunters"]["tiebreak"] == -150.0
    assert trainer.best_panel["evader"]["tiebreak"] == 250.0
    _, algos, _ = load_algorithms(trainer.run_dir / "checkpoints" / "best.pt")
    torch.testing.assert_close(next(iter(algos["hunters"].parameters())), hunters_best)
    torch.testing.assert_close(next(iter(algos["evader"].parameters())), evader_best)
    # a higher score still wins over any length, and a panel without a capture has no
    # tie-break to win one with
    trainer._keep_best({"hunters_score": 0.0, "hunters_steps_to_capture": 1.0,
                        "evader_score": 0.1, "evader_steps_to_capture": 10.0})
    assert trainer.best_panel["evader"]["score"] == 0.1
    assert trainer.best_panel["hunters"]["tiebreak"] == -150.0
    trainer._keep_best({"hunters_score": 0.5, "hunters_steps_to_capture": math.nan,
                        "evader_score": 0.1, "evader_steps_to_capture": math.nan})
    assert trainer.best_panel["hunters"]["tiebreak"] == -150.0
    assert trainer.best_panel["evader"]["tiebreak"] == 10.0
    # equal rates reached by other sums are equal: (0.1 + 0.1 + 0.1) / 0.6 against 0.5
    assert (0.1 + 0.1 + 0.1) / 0.6 != 0.5
    trainer._keep_best({"hunters_score": (0.1 + 0.1 + 0.1) / 0.6,
                        "hunters_steps_to_capture": 140.0})
    assert trainer.best_panel["hunters"]["tiebreak"] == -140.0


def test_a_run_from_before_per_group_bests_resumes_onto_its_best_pt(tmp_path):
    # its checkpoint holds one joint score; best.pt holds both groups and their scores
    from rcmac.checkpoint import load_resumable, save_checkpoint
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1024")
    trainer = Trainer(cfg)
    best = trainer.run_dir / "checkpoints" / "best.pt"
    best.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint({"config": {}, "kind": "best", "counters": dict(trainer.counters),
                     "algorithms": {g: a.state_dict() for g, a in trainer.algos.items()},
                     "panel": {"hunters_score": 0.7, "evader_score": 0.2}}, best)
    trainer.best_panel = {"score": 0.45, **trainer.counters, "elapsed_s": 0.0}
    trainer.save("latest")
    again = Trainer(cfg, resume=load_resumable(tmp_path))
    assert again.best_panel["hunters"]["score"] == 0.7
    assert again.best_panel["evader"]["score"] == 0.2
    again._keep_best({"hunters_score": 0.6, "evader_score": 0.3})  # the evader alone improves
    assert again.best_panel["hunters"]["score"] == 0.7
    assert again.best_panel["evader"]["score"] == 0.3


def test_the_final_panel_plays_mean_actions_at_the_jittered_start_when_asked(tmp_path):
    # eval.panel_mean_jitter: the panel again with the policies' mean actions, at a jittered
    # start only (at the fixed start every mean-action game would be the same game)
    from rcmac.cli import final_panel, panel_report
    from rcmac.training.config import EvalConfig
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1024", "eval.panel=true",
                      "eval.scripted_episodes=2", "eval.panel_mean_jitter=10")
    trainer = Trainer(cfg)
    trainer._keep_best({"hunters_score": 0.5, "evader_score": 0.5})  # a best.pt to play
    out = final_panel(cfg, trainer, trainer.run_dir)
    assert set(out) == {"final", "final_mean", "best", "best_mean"}
    for which in ("final_mean", "best_mean"):
        cells = [k for k in out[which] if "_vs_" in k]
        assert cells and all(k.endswith("@10") for k in cells)
        assert {"hunters_vs_straight@10", "evader_vs_intercept@10"} <= set(cells)
    assert "hunters_vs_straight@0" in out["final"]  # the sampled panel as before
    saved = json.loads((trainer.run_dir / "eval" / "panel.json").read_text())
    assert set(saved) == set(out)
    heads = [line for line in panel_report(out, 2) if "against the scripted panel" in line]
    assert [h.split("(")[1].split(",")[0:2] for h in heads] == [
        ["final.pt", " 2 games per cell"], ["final.pt", " mean actions"],
        ["best.pt", " 2 games per cell"], ["best.pt", " mean actions"]]
    for bad in (0.0, -5.0, float("nan")):
        with pytest.raises(ValueError, match="panel_mean_jitter"):
            EvalConfig(panel_mean_jitter=bad)


def test_the_evasive_evader_beats_the_scripted_hunters_in_a():
    # the panel's third evader: a break turn near contact that intercept and pursuit miss
    for hunters in ("intercept", "pursuit"):
        env = AUVHuntEnv("A", num_envs=8, seed=0, start_jitter=10.0, max_steps=400)
        eps, _ = play_test_episodes(env, make_scripted_policy(env, hunters, "evasive"),
                                    record=0)
        assert summarize(eps)["capture_rate"] == 0.0
        env = AUVHuntEnv("A", num_envs=8, seed=0, start_jitter=10.0, max_steps=400)
        eps, _ = play_test_episodes(env, make_scripted_policy(env, hunters, "straight"),
                                    record=0)
        assert summarize(eps)["capture_rate"] == 1.0


def test_jump_start_guides_the_first_steps_then_hands_over():
    from rcmac.policies import JumpStart

    env = AUVHuntEnv("A", num_envs=400, seed=0)
    guide = make_scripted_policy(env, "intercept", "straight").policies["hunters"]
    learner = make_scripted_policy(env, "pursuit", "straight").policies["hunters"]
    js = JumpStart("hunters", learner, guide, num_envs=400, horizon_max=20,
                   generator=torch.Generator().manual_seed(0))
    td = env.reset()
    td = js(td)
    assert 0 <= int(js.horizon.min()) and int(js.horizon.max()) == 20
    assert (js.horizon == 0).any()  # some games are the learner's from the first step
    td["step_count"][:] = 10  # mid-game: guided where 10 < horizon
    td = js(td)
    want = torch.where((js.horizon > 10).view(-1, 1, 1),
                       guide(td.clone())["hunters", "action"],
                       learner(td.clone())["hunters", "action"])
    torch.testing.assert_close(td["hunters", "action"], want)


def test_jump_start_horizon_falls_to_zero_at_until(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1000",
                      "+train.jump_start.hunters={policy:intercept,steps:100,until:0.5}")
    trainer = Trainer(cfg)
    js = trainer.jump_starts["hunters"]
    trainer._schedule_jump_starts()
    assert js.horizon_max == 100
    trainer.counters["frames"] = 250  # a quarter of the budget: half way to until
    trainer._schedule_jump_starts()
    assert js.horizon_max == 50
    trainer.counters["frames"] = 600  # past until: the learner alone
    trainer._schedule_jump_starts()
    assert js.horizon_max == 0
    with pytest.raises(ValueError, match="until"):
        TrainConfig(jump_start={"hunters": {"until": 0.0}})


def test_learn_from_starts_a_group_late(tmp_path):
    """``train.learn_from.evader=0.4``: the hunters learn alone first, then both."""
    from rcmac.training.trainer import Trainer

    trainer = Trainer(compose_cfg(tmp_path, "train.max_frames=1000",
                                  "+train.learn_from.evader=0.4"))
    assert trainer.learning_now() == ["hunters"]
    trainer.counters["frames"] = 400
    assert trainer.learning_now() == ["hunters", "evader"]
    trainer.release_run_dir()


def _episode(outcome, evader_member, index=1):
    from rcmac.evaluation.metrics import Episode

    return Episode(index=index, outcome=int(outcome), steps=10, hunters_reward=0.0,
                   evader_reward=0.0, evader_member=evader_member)


def test_prioritized_play_gives_the_scripted_share_to_the_players_that_win():
    from rcmac.envs.rules import Outcome

    env = AUVHuntEnv("A", num_envs=16, seed=0)
    learner = EVADER_POLICIES["potential"].from_env(env)
    policies = {"hunters": make_scripted_policy(env).policies["hunters"], "evader": learner}
    play = {"evader": PlayConfig(current=0.5, scripted={"straight": 0.25, "evasive": 0.25},
                                 prioritize=2.0, window=50)}
    pool = OpponentPool(policies, play, env, pool_size=0, seed=0)
    group = pool.groups["evader"]
    assert group.names == ["current", "straight", "evasive"]
    assert group.policy.weights.tolist() == [0.5, 0.25, 0.25]  # no games yet: as configured
    # the hunters catch the straight evader (member 1) in every game, the evasive (2) in none
    games = [_episode(Outcome.CAPTURED, 1, i) for i in range(40)]
    games += [_episode(Outcome.ESCAPED, 2, i) for i in range(40)]
    games += [_episode(Outcome.CAPTURED, None)]  # a game without a mixture member: ignored
    pool.record(games)
    current, straight, evasive = group.policy.weights.tolist()
    # win rates 1/42 and 41/42, squared: the evasive evader gets nearly all the share
    assert current == pytest.approx(0.5)
    assert straight + evasive == pytest.approx(0.5)
    assert evasive / straight == pytest.approx((41 / 1) ** 2, rel=1e-5)
    m = pool.metrics()
    assert m["play/evader/straight_won"] == 0.0 and m["play/evader/evasive_won"] == 1.0
    assert m["play/evader/evasive_share"] == pytest.approx(evasive)
    # the window (50) forgets: the straight evader now escapes 50 games in a row
    pool.record([_episode(Outcome.TIMEOUT, 1, i) for i in range(50)])
    w = group.policy.weights.tolist()
    assert w[1] / w[2] == pytest.approx(((51 / 52) / (41 / 42)) ** 2, rel=1e-5)
    other = OpponentPool(policies, play, env, pool_size=0, seed=0)
    other.load_state_dict(pool.state_dict())  # an exact resume keeps the results
    assert other.groups["evader"].policy.weights.tolist() == group.policy.weights.tolist()
    # without prioritize the shares stay as configured; results are still logged
    plain = OpponentPool(policies, {"evader": PlayConfig(current=0.5, scripted={
        "straight": 0.25, "evasive": 0.25})}, env, pool_size=0, seed=0)
    plain.record(games)
    assert plain.groups["evader"].policy.weights.tolist() == [0.5, 0.25, 0.25]
    assert plain.metrics()["play/evader/evasive_won"] == 1.0
    with pytest.raises(ValueError, match="prioritize"):
        PlayConfig(prioritize=-1.0)
    with pytest.raises(ValueError, match="window"):
        PlayConfig(window=0)


def test_training_games_are_credited_to_the_member_that_played_them(tmp_path):
    """The collected batch names each game's member; the episodes and train.csv carry it."""
    import csv

    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=6000", "env.game.max_steps=40",
                      "+train.play.evader={current:0.0,scripted:{straight:0.5,evasive:0.5},"
                      "prioritize:1.0}")
    trainer = Trainer(cfg)
    trainer.train()
    episodes = trainer.tracker.episodes
    assert episodes and {e.evader_member for e in episodes} == {1, 2}
    assert all(e.hunters_member is None for e in episodes)  # the hunters play alone
    group = trainer.opponents.groups["evader"]
    assert sum(len(r) for r in group.results) == len(episodes)
    with (trainer.run_dir / "metrics" / "train.csv").open() as f:
        row = list(csv.DictReader(f))[-1]
    assert {"play/evader/straight_won", "play/evader/evasive_share"} <= set(row)
    with (trainer.run_dir / "metrics" / "episodes.csv").open() as f:
        assert {r["evader_member"] for r in csv.DictReader(f)} == {"1", "2"}


def test_the_documented_prioritize_commands_compose(tmp_path):
    # docs/training.md#prioritized: added to the recipe's play entry, or in one of your own
    cfg = compose_cfg(tmp_path, "+preset=hunt", "+train.play.evader.prioritize=2")
    train = TrainConfig(play=dict(cfg.train.play))
    assert train.play["evader"].prioritize == 2.0
    assert train.play["evader"].scripted["evasive"] == 0.1  # the rest of the recipe's entry
    cfg = compose_cfg(tmp_path, "+train.play.evader={current: 0.5, scripted: {potential: 0.25, "
                      "evasive: 0.25}, prioritize: 1}")
    assert TrainConfig(play=dict(cfg.train.play)).play["evader"].prioritize == 1.0


def test_the_panel_every_n_batches_comes_at_the_same_frames_whatever_the_load(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=2048",
                      "train.panel_every_min=null", "train.panel_every_batches=3",
                      "train.panel_episodes=2", "train.panel_jitters=[0.0]",
                      drop=("train.episodes",))
    trainer = Trainer(cfg)
    trainer.train()
    per_batch = trainer.cfg.env.num_envs * trainer.cfg.train.steps_per_batch
    rows = [json.loads(line) for line in
            (tmp_path / "metrics" / "panel.jsonl").read_text().splitlines()]
    batches = trainer.counters["batches"]
    assert len(rows) >= batches // 3 and batches >= 6
    assert [r["frames"] for r in rows[:batches // 3]] == [
        3 * per_batch * (k + 1) for k in range(batches // 3)]
    with pytest.raises(ValueError, match="panel_every_batches=0"):
        TrainConfig(panel_every_batches=0)


def test_group_updates_give_each_group_its_own_number_of_steps(tmp_path, monkeypatch):
    """``train.group_updates.<group>=N``: that group takes N gradient steps per collected
    batch, the others ``train.updates_per_batch``; a group at 0 does not learn."""
    from rcmac.training.trainer import Trainer

    def steps(*overrides):
        trainer = Trainer(compose_cfg(tmp_path / f"run{len(list(tmp_path.iterdir()))}",
                                      "train.max_frames=1000",
                                      "train.updates_per_batch=2", *overrides))
        calls = []
        for g in trainer.algos:
            monkeypatch.setattr(trainer.buffers[g], "sample", lambda: "batch")
            monkeypatch.setattr(trainer.algos[g], "update",
                                lambda batch, g=g, **kw: calls.append(g) or {})
        before = trainer.counters["updates"]
        trainer._updates(trainer.cfg.train.updates_per_batch)
        rounds = trainer.counters["updates"] - before
        trainer.release_run_dir()
        return {g: calls.count(g) for g in ("hunters", "evader")}, rounds

    assert steps() == ({"hunters": 2, "evader": 2}, 2)
    assert steps("+train.group_updates.evader=5") == ({"hunters": 2, "evader": 5}, 5)
    assert steps("+train.group_updates.hunters=0") == ({"hunters": 0, "evader": 2}, 2)


def test_alternate_gives_the_teams_turns_inside_its_window(tmp_path):
    """``+train.alternate={period: 0.2, start: 0.2, until: 0.8}``: both teams learn before
    20% of the budget and from 80% on; between, one team at a time for a fifth of the
    budget each, hunters first; ``order`` reverses that, and ``train.freeze`` still holds."""
    from rcmac.training.trainer import Trainer

    def learning(*overrides, at=(0, 100, 200, 399, 401, 601, 799, 800, 999)):
        trainer = Trainer(compose_cfg(tmp_path / f"run{len(list(tmp_path.iterdir()))}",
                                      "train.max_frames=1000", *overrides))
        seen = []
        for frames in at:
            trainer.counters["frames"] = frames
            seen.append(trainer.learning_now())
        trainer.release_run_dir()
        return seen

    both, h, e = ["hunters", "evader"], ["hunters"], ["evader"]
    window = "+train.alternate={period: 0.2, start: 0.2, until: 0.8}"
    assert learning(window) == [both, both, h, h, e, h, h, both, both]
    assert learning("+train.alternate={period: 0.2, start: 0.2, until: 0.8, "
                    "order: [evader, hunters]}") == [both, both, e, e, h, e, e, both, both]
    # the evader frozen at 50%: its later turns pass with nobody learning
    assert learning(window, "+train.freeze.evader=0.5") == [both, both, h, h, e, h, h, h, h]
    with pytest.raises(ValueError, match="shark"):
        learning("+train.alternate={order: [hunters, shark]}")


def test_alternate_is_checked():
    with pytest.raises(ValueError, match="period"):
        TrainConfig(alternate={"period": 0.0})
    with pytest.raises(ValueError, match="start < until"):
        TrainConfig(alternate={"start": 0.6, "until": 0.5})
    with pytest.raises(ValueError, match="unknown key"):
        TrainConfig(alternate={"every": 0.1})
    with pytest.raises(ValueError, match="distinct"):
        TrainConfig(alternate={"order": ["hunters", "hunters"]})


def test_the_panel_plays_once_more_at_the_end_so_best_pt_may_be_the_final_policy(tmp_path):
    # train.panel_at_end: the last panel row is at the final frame count, best.pt is chosen
    # among every policy up to final.pt's, and a finished run resumed plays no panel again
    from rcmac.checkpoint import load_resumable
    from rcmac.training.trainer import Trainer

    common = ("train.episodes=100000", "train.max_frames=1280", "train.panel_every_min=null",
              "train.panel_every_batches=3", "train.panel_episodes=2", "train.panel_jitters=[0.0]")
    rows, cfgs = {}, {}
    for at_end in (True, False):
        run = tmp_path / str(at_end)
        cfgs[at_end] = compose_cfg(run, *common, f"train.panel_at_end={at_end}",
                                   drop=("train.episodes",))
        trainer = Trainer(cfgs[at_end])
        trainer.train()
        frames, batches = trainer.counters["frames"], trainer.counters["batches"]
        assert batches % 3 != 0  # the timed panels do not fall on the last batch
        rows[at_end] = [json.loads(line) for line in
                        (run / "metrics" / "panel.jsonl").read_text().splitlines()]
        assert len(rows[at_end]) == batches // 3 + at_end
        assert (rows[at_end][-1]["frames"] == frames) is at_end

    def played(rs):  # (the wall time aside)
        return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in rs]

    assert played(rows[True][:-1]) == played(rows[False])  # the extra panel changes nothing before it
    run = tmp_path / "True"
    Trainer(cfgs[True], resume=load_resumable(run / "checkpoints" / "final.pt")).train()
    assert len((run / "metrics" / "panel.jsonl").read_text().splitlines()) == len(rows[True])
