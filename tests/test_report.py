"""``rcmac-report``: reads a sweep folder, numbers across seeds with 95% intervals, figures."""

import json
import math

import pytest
import yaml

from rcmac.evaluation.stats import mean_ci
from rcmac.report import find_runs, label_of, main, write_report


def fake_run(root, name, algo, scenario, seed, capture, first=None, episodes=120,
             mode="paper"):
    run = root / name
    (run / "eval").mkdir(parents=True)
    (run / "metrics").mkdir()
    algo_cfg = {"name": algo, **({"competitor_mode": mode} if algo == "rcmac" else {})}
    cfg = {"seed": seed, "scenario": {"name": scenario}, "env": {"num_envs": 8},
           "algo": {"hunters": {**algo_cfg, "num_cells": [64, 64]}, "evader": dict(algo_cfg)},
           "train": {"max_minutes": 1.0, "episodes": 1000, "num_threads": 1},
           "eval": {"episodes": 50}}
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run / "eval" / "summary.json").write_text(json.dumps({
        "capture_rate": capture, "escape_rate": 1 - capture, "collision_rate": 0.0,
        "timeout_rate": 0.0, "mean_steps_to_capture": 300.0 if capture else None,
        "first_capture_episode_training": first, "training_episodes": episodes,
        "training_wall_time_s": 60.0,
        "hunters_reward_per_step": 0.1, "evader_reward_per_step": -0.1,
        "vs_scripted": {"hunters_vs_straight": {"capture_rate": 0.5}}}))
    (run / "metrics" / "train_summary.json").write_text(json.dumps({"frames": 1000,
                                                                    "updates": 50}))
    lines = ["index,outcome,steps,hunters_reward,evader_reward,frames"]
    lines += [f"{i},{1 if i % 3 == 0 else 3},{100 + i},{i * 0.5},{-i * 0.5},{i * 10}"
              for i in range(1, episodes + 1)]
    (run / "metrics" / "episodes.csv").write_text("\n".join(lines) + "\n")
    log = ["frames,hunters/competitor_opponent_mean,hunters/opponent_action_mean,"
           "hunters/competitor_opponent_mse"]
    log += [f"{f},{0.1 * k},{0.2},{1.0 / (k + 1)}" for k, f in enumerate(range(0, 1001, 100))]
    (run / "metrics" / "train.csv").write_text("\n".join(log) + "\n")
    return run


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    for i, (algo, capture) in enumerate([("rcmac", 0.2), ("rcmac", 0.4), ("rcmac", 0.6),
                                         ("maddpg", 0.0), ("maddpg", 0.1), ("maddpg", 0.2)]):
        for scenario in ("A", "C"):
            fake_run(root / "comparison", f"{scenario}{i}", algo, scenario, seed=i % 3,
                     capture=capture, first=10 * (i + 1) if capture else None)
    fake_run(root / "ablation", "0", "rcmac", "B", 0, 0.3, mode="adversarial")
    (root / "comparison" / "unfinished").mkdir()  # a run without eval/ is skipped
    return root


def test_mean_ci_is_students_t_interval():
    ci = mean_ci([0.2, 0.4, 0.6])
    # mean 0.4, s = 0.2, sem = 0.2 / sqrt(3), t(0.975, df=2) = 4.3027
    half = 4.302652729911275 * 0.2 / math.sqrt(3)
    assert ci.mean == pytest.approx(0.4)
    assert (ci.low, ci.high) == (pytest.approx(0.4 - half), pytest.approx(0.4 + half))
    missing = mean_ci([None, 120.0, float("nan")])
    assert missing.n == 1 and missing.total == 3 and missing.mean == 120.0
    assert "1/3 seeds" in missing.format()
    assert mean_ci([]).format() == "n/a"
    rate = mean_ci([0.0, 0.0, 1.0], bounds=(0.0, 1.0))  # a rate's interval stays in [0, 1]
    assert rate.low == 0.0 and rate.high == 1.0 and mean_ci([0.0, 0.0, 1.0]).low < 0


def test_labels_name_algorithms_and_the_ablation():
    base = {"algo": {"hunters": {"name": "rcmac"}, "evader": {"name": "rcmac"}}}
    assert label_of(base) == "rcmac"
    adv = {"algo": {g: {"name": "rcmac", "competitor_mode": "adversarial"}
                    for g in ("hunters", "evader")}}
    assert label_of(adv) == "rcmac (adversarial)"
    mixed = {"algo": {"hunters": {"name": "rcmac"}, "evader": {"name": "maddpg"}}}
    assert label_of(mixed) == "hunters rcmac vs evader maddpg"


def test_report_from_a_sweep_folder(sweep):
    assert len(find_runs(sweep)) == 13
    path = write_report(sweep, command="make reproduce")
    md = path.read_text()
    assert "make reproduce" in md
    assert "| A | rcmac | 3 | 40.0% [" in md  # mean over the three seeds, with its interval
    assert "| A | maddpg | 3 | 10.0% [" in md
    assert "| B | rcmac (adversarial) | 1 | 30.0% |" in md
    data = json.loads((path.parent / "report.json").read_text())
    cell = data["rcmac|C"]["capture_rate"]
    assert cell["mean"] == pytest.approx(0.4) and cell["n"] == 3
    assert data["maddpg|A"]["first_capture_episode"]["n"] == 2  # one seed never captured
    for fig in ("fig11_rcmac_vs_maddpg_C.png", "fig12_capture_rate.png",
                "fig13_competitor_model.png"):
        assert (path.parent / fig).stat().st_size > 10_000, fig


def test_report_cli_on_an_empty_folder_is_a_clear_error(tmp_path, capsys):
    assert main([str(tmp_path)]) == 2
    assert "no finished runs" in capsys.readouterr().err


def test_time_to_80_percent_from_the_training_games_and_the_panel(tmp_path):
    from rcmac.envs.rules import Outcome
    from rcmac.report import _read_run, frames_to_training_capture, to_panel_capture

    run = fake_run(tmp_path, "r", "rcmac", "A", 0, 0.5)
    captured, escaped = int(Outcome.CAPTURED), int(Outcome.ESCAPED)
    outcomes = [escaped] * 200 + [captured] * 300  # the window of 200 reaches 80% at 360
    lines = ["index,outcome,steps,hunters_reward,evader_reward,frames"]
    lines += [f"{i},{o},100,0,0,{1000 * i}" for i, o in enumerate(outcomes, 1)]
    (run / "metrics" / "episodes.csv").write_text("\n".join(lines) + "\n")
    panel = [{"frames": 5000, "elapsed_s": 60.0, "hunters_vs_straight@0": {"capture_rate": 1.0},
              "hunters_vs_potential@0": {"capture_rate": 0.5}},   # mean 75%: not yet
             {"frames": 9000, "elapsed_s": 120.0, "hunters_vs_straight@0": {"capture_rate": 0.9},
              "hunters_vs_potential@0": {"capture_rate": 0.7}}]   # mean 80%
    (run / "metrics" / "panel.jsonl").write_text(
        "\n".join(json.dumps(p) for p in panel) + "\n{\"cut by a ki")
    r = _read_run(run)
    assert frames_to_training_capture(r) == 360_000
    assert to_panel_capture(r) == 9000 and to_panel_capture(r, key="elapsed_s") == 120.0
    assert to_panel_capture(r, rate=0.95) is None
    (run / "metrics" / "episodes.csv").write_text("\n".join(lines[:300]) + "\n")
    assert frames_to_training_capture(_read_run(run)) is None  # never got there


def test_the_papers_claims_are_decided_by_the_probability_of_improvement(tmp_path):
    from rcmac.report import find_runs, paper_claims

    for i in range(3):
        fake_run(tmp_path, f"r{i}", "rcmac", "A", i, capture=0.7 + 0.1 * i, first=50 + i * 10)
        fake_run(tmp_path, f"m{i}", "maddpg", "A", i, capture=0.1 * i)
        fake_run(tmp_path, f"rc{i}", "rcmac", "C", i, capture=0.1 * i, first=1 + i)
        fake_run(tmp_path, f"mc{i}", "maddpg", "C", i, capture=0.5 + 0.1 * i)
    claims = {c: v for c, _, v in paper_claims(find_runs(tmp_path), {})}
    assert claims["A: RCMAC's hunters capture more than MADDPG's"] == "**reproduced**"
    assert claims["C: RCMAC's hunters capture more than MADDPG's"].startswith("**not reproduced**")
    assert claims["A: RCMAC's first capture in training at episode 60"] == "**reproduced**"
    assert claims["C: RCMAC's first capture in training at episode 3"] == "**reproduced**"
    assert claims["more hunters capture earlier (first capture C before B before A)"] \
        == "**reproduced**"


def test_a_competitor_model_whose_error_rises_has_not_converged(tmp_path):
    from rcmac.report import (
        _read_run,
        find_runs,
        frames_to_model_convergence,
        model_error,
        paper_claims,
    )

    falling = fake_run(tmp_path / "f", "r0", "rcmac", "A", 0, capture=1.0)  # MSE 1/(k+1)
    # early: median of the first two rows (1, 1/2); end: of the last two (1/10, 1/11)
    assert model_error(_read_run(falling)) == pytest.approx((0.75, (1 / 10 + 1 / 11) / 2))
    assert frames_to_model_convergence(_read_run(falling)) == 500  # 1/6 <= 2 * 0.0955 from k=5
    for i, algo in enumerate(("rcmac", "maddpg")):  # in self-play the error grows
        run = fake_run(tmp_path / "r", f"{algo}{i}", algo, "A", i, capture=1.0)
        log = ["frames,hunters/competitor_opponent_mse"]
        log += [f"{f},{0.2 + 0.05 * k}" for k, f in enumerate(range(0, 1001, 100))]
        (run / "metrics" / "train.csv").write_text("\n".join(log) + "\n")
        assert frames_to_model_convergence(_read_run(run)) is None
    claims = {c: (m, v) for c, m, v in paper_claims(find_runs(tmp_path / "r"), {})}
    measured, verdict = claims["RCMAC's competitor model converges earlier than MADDPG's "
                               "inferred policies"]
    assert verdict.startswith("undecided") and "did not converge" in verdict
    assert "A RCMAC 0.225 -> 0.675" in measured and "A MADDPG 0.225 -> 0.675" in measured


def test_each_runs_test_panel_is_in_the_runs_table(tmp_path):
    run = fake_run(tmp_path, "r0", "rcmac", "A", 0, capture=1.0)
    fake_run(tmp_path, "m0", "maddpg", "A", 0, capture=0.5)  # no panel: empty cells
    cell = lambda rate: {"episodes": 500, "capture_rate": rate}  # noqa: E731
    (run / "eval" / "panel.json").write_text(json.dumps({
        "final": {"hunters_vs_evasive@0": cell(0.134), "hunters_vs_evasive@10": cell(0.5),
                  "hunters_vs_straight@0": cell(1.0), "evader_vs_intercept@0": cell(1.0)},
        "best": {"hunters_vs_evasive@0": cell(0.006), "hunters_vs_straight@0": cell(1.0),
                 "evader_vs_intercept@0": cell(0.9)}}))
    text = write_report(tmp_path).read_text()
    runs = text[text.index("## Runs"):]
    assert ("| hunters vs straight | hunters vs evasive | evader vs intercept |" in runs)
    assert "| 100.0% (100.0%) | 13.4% (0.6%) | 100.0% (90.0%) |" in runs  # final (best)
    assert "| maddpg | A | 0 | 50.0% | 50.0% | 120 | | | |" in runs


def test_the_capture_claim_scores_both_algorithms_against_the_same_evaders(tmp_path):
    """MADDPG's evaders are the hardest to catch: "the other algorithms' evaders" would score
    RCMAC's hunters against them and MADDPG's not, so the claim reads the third algorithm's
    evaders, which both meet."""
    from rcmac.report import common_opponent_scores, find_runs, paper_claims

    for i in range(3):
        fake_run(tmp_path, f"r{i}", "rcmac", "A", i, capture=1.0)
        fake_run(tmp_path, f"m{i}", "maddpg", "A", i, capture=1.0)
    algos = ("rcmac", "maddpg", "masac")
    caught = {("rcmac", "rcmac"): 1.0, ("rcmac", "maddpg"): 0.5, ("rcmac", "masac"): 0.9,
              ("maddpg", "rcmac"): 1.0, ("maddpg", "maddpg"): 0.5, ("maddpg", "masac"): 0.6,
              ("masac", "rcmac"): 1.0, ("masac", "maddpg"): 0.5, ("masac", "masac"): 0.8}
    labels = [f"{a}/seed{i}" for a in algos for i in range(3)]
    matrix = [[caught[h.split("/")[0], e.split("/")[0]] for e in labels] + [1.0]
              for h in labels]
    runs = {lab: {"algorithm": lab.split("/")[0]} for lab in labels}  # as summarize writes
    t = {"crossplay": {"hunters": labels, "evaders": [*labels, "scripted straight"],
                       "capture_rate": matrix}, "run_scores": runs}
    common, against = common_opponent_scores(t, "rcmac", "maddpg")
    assert against == ["masac"]
    assert common == {"rcmac": [0.9] * 3, "maddpg": [0.6] * 3}
    claims = {c: (m, v) for c, m, v in paper_claims(find_runs(tmp_path), {"final": {"A": t}})}
    measured, verdict = claims["A: RCMAC's hunters capture more than MADDPG's"]
    assert verdict == "**reproduced**" and "evaders of masac" in measured
    # with two algorithms alone, both are scored against every learned evader
    two = [j for j, lab in enumerate(labels) if not lab.startswith("masac")]
    t2 = {"crossplay": {"hunters": [labels[j] for j in two], "evaders": [labels[j] for j in two],
                        "capture_rate": [[matrix[i][j] for j in two] for i in two]},
          "run_scores": runs}
    common, against = common_opponent_scores(t2, "rcmac", "maddpg")
    assert against == ["maddpg", "rcmac"] and common["rcmac"] == [0.75] * 3


def test_the_aggregate_compares_both_algorithms_against_the_same_opponents():
    """The P column of the rows against other algorithms' players scores RCMAC and MADDPG
    on MASAC's players alone. MADDPG's evaders, which among "the other algorithms'" only
    RCMAC's hunters meet, are the hardest to catch: by the plain score MADDPG's hunters
    look better (0.75 against 0.70), on the same evaders RCMAC's are (0.9 against 0.8)."""
    from rcmac.report import aggregate_tournaments, common_opponent_scores

    algos = ("rcmac", "maddpg", "masac")
    caught = {("rcmac", "rcmac"): 1.0, ("rcmac", "maddpg"): 0.5, ("rcmac", "masac"): 0.9,
              ("maddpg", "rcmac"): 0.7, ("maddpg", "maddpg"): 0.5, ("maddpg", "masac"): 0.8,
              ("masac", "rcmac"): 1.0, ("masac", "maddpg"): 0.4, ("masac", "masac"): 0.8}
    labels = [f"{a}/seed{i}" for a in algos for i in range(3)]
    matrix = [[caught[h.split("/")[0], e.split("/")[0]] for e in labels] for h in labels]
    plain = {a: {"hunters_vs_other_algorithms": sum(caught[a, b] for b in algos if b != a) / 2,
                 "evader_caught_by_other_algorithms":
                     sum(caught[b, a] for b in algos if b != a) / 2} for a in algos}
    runs = {lab: {"algorithm": lab.split("/")[0], **plain[lab.split("/")[0]]} for lab in labels}
    t = {"crossplay": {"hunters": labels, "evaders": labels, "capture_rate": matrix},
         "run_scores": runs}
    common, against = common_opponent_scores(t, "rcmac", "maddpg", side="evader")
    assert against == ["masac"]  # the evaders against MASAC's hunters: caught 1.0 and 0.4
    assert common["rcmac"] == pytest.approx([0.0] * 3)
    assert common["maddpg"] == pytest.approx([0.6] * 3)
    agg = aggregate_tournaments({"A": t})
    hunters = agg["hunters vs other algorithms' evaders"]
    assert hunters["iqm"]["rcmac"].value == pytest.approx(0.70)  # the IQM keeps the plain score
    assert hunters["iqm"]["maddpg"].value == pytest.approx(0.75)
    assert hunters["probability_of_improvement"]["maddpg"].value == 1.0  # plain: 0.0
    evader = agg["evader uncaught by other algorithms' hunters"]
    assert evader["probability_of_improvement"]["maddpg"].value == 0.0
