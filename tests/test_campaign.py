"""``rcmac-campaign``: a campaign file read as runs, skipping finished runs, resuming
interrupted ones, the tournament and the report's aggregate statistics."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from rcmac.campaign import (
    ABORTED,
    FINISHED,
    INTERRUPTED,
    TODO,
    CampaignError,
    command_for,
    load_campaign,
    main,
    run_state,
)
from rcmac.evaluation.stats import iqm, iqm_ci, probability_of_improvement

TINY = ["train.max_minutes=null", "train.num_threads=1", "train.progress=false",
        "env.num_envs=4", "eval.episodes=8", "eval.scripted_opponents=false",
        "eval.panel=false", "train.panel_every_min=null", "train.batch_size=32",
        "train.steps_per_batch=4", "train.updates_per_batch=1",
        "algo.hunters.num_cells=[16]", "algo.evader.num_cells=[16]",
        "train.snapshot_every_min=null", "train.snapshot_every_batches=5",
        "train.checkpoint_every_min=null", "train.checkpoint_every_batches=5"]


def write_spec(path: Path, frames: int, **extra) -> Path:
    spec = {"name": "tiny", "jobs": 2, "presets": ["make_train", "hunt"], "overrides": TINY,
            "algorithms": {"rcmac": {"overrides": ["algo=rcmac_hunt"]},
                           "masac": {"overrides": ["algo=masac"]}},
            "scenarios": {"a": {"seeds": [0], "overrides": [
                "scenario=a", f"train.max_frames={frames}"]}},
            "tournament": {"games": 4}, **extra}
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def test_the_comparison_campaign_is_the_issue_grid_seed_by_seed():
    c = load_campaign("comparison", out="/tmp/x")
    names = [r.name for r in c.runs]
    assert len(c.runs) == 5 * 3 + 3 * 4 + 3 * 3  # A 5 seeds, B 3 (+ the ablation), C 3
    assert names[:4] == ["a/rcmac/seed0", "a/maddpg/seed0", "a/masac/seed0", "a/rcmac/seed1"]
    assert "b/rcmac_adversarial/seed2" in names and "a/rcmac_adversarial/seed0" not in names
    b = next(r for r in c.runs if r.scenario == "b")
    assert b.overrides[0] == "+preset=[make_train,hunt,evader_guided,team_sampled]"
    maddpg_b = next(r for r in c.runs if r.name == "b/maddpg/seed0")
    assert maddpg_b.overrides[-2:] == ("~algo.hunters.imitate_at", "~algo.hunters.target_entropy")
    assert b.folder == Path("/tmp/x/b/rcmac/seed0")
    assert "hydra.run.dir=/tmp/x/a/rcmac/seed0" in c.runs[0].train_command()


def test_every_cell_of_the_comparison_composes_into_a_valid_config():
    """Each algorithm x scenario of the shipped campaign is a config rcmac-train accepts
    (MADDPG, say, has no entropy temperature to set)."""
    from hydra import compose, initialize_config_dir

    from rcmac.cli import CONF_DIR
    from rcmac.training.config import validate_config

    c = load_campaign("comparison")
    cells = {(r.scenario, r.algorithm): r for r in c.runs}
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        for (scen, algo), r in cells.items():
            cfg = compose("config", overrides=[*r.overrides, "run_dir=/tmp/never"])
            validate_config(cfg)
            assert cfg.scenario.name.lower() == scen
            want = {"rcmac_adversarial": "rcmac"}.get(algo, algo)
            assert cfg.algo.hunters.name == want == cfg.algo.evader.name


@pytest.mark.parametrize("change, message", [
    ({"scenarios": None}, "'scenarios' is missing"),
    ({"scenarios": {"a": {"seeds": [0, 0]}}}, "repeats a seed"),
    ({"scenarios": {"a": {"seeds": "0,1"}}}, "seeds: a list of integers"),
    ({"scenarios": {"a": {"seeds": [0], "overides": []}}}, "unknown key(s) overides"),
    ({"overrides": ["seed=3"]}, "the campaign sets seed itself"),
    ({"jobs": 0}, "jobs=0"),
    ({"algorithm": {}}, "unknown key(s) algorithm"),
    ({"scenarios": {"a": {"seeds": [0], "algorithms": {"ppo": ["x=1"]}}}},
     "scenarios.a.algorithms: a mapping from the campaign's algorithms (masac, rcmac)"),
    ({"scenarios": {"a": {"seeds": [0], "algorithms": {"rcmac": "x=1"}}}},
     "scenarios.a.algorithms.rcmac: a list of strings"),
    ({"algorithms": {"rcmac": {"overrides": ["algo=rcmac_hunt"], "scenarios": ["b"]}},
      "scenarios": {"a": {"seeds": [0], "algorithms": {"rcmac": ["x=1"]}}}},
     "scenarios.a.algorithms.rcmac: rcmac does not run in a"),
])
def test_a_bad_campaign_file_is_refused_by_name(tmp_path, change, message):
    spec = yaml.safe_load(write_spec(tmp_path / "c.yaml", 100).read_text())
    spec.update(change)
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(spec))
    with pytest.raises(CampaignError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_campaign(tmp_path / "c.yaml")


def test_a_scenario_can_give_one_algorithm_overrides_of_its_own(tmp_path):
    # a lever one algorithm has in one scenario alone: last on that cell's command line
    spec = yaml.safe_load(write_spec(tmp_path / "c.yaml", 100).read_text())
    spec["scenarios"]["b"] = {"seeds": [0], "overrides": ["scenario=b"],
                              "algorithms": {"masac": ["algo.hunters.imitate_at=sample"]}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(spec))
    runs = {r.name: r.overrides for r in load_campaign(tmp_path / "c.yaml").runs}
    assert runs["b/masac/seed0"][-1] == "algo.hunters.imitate_at=sample"
    assert all("algo.hunters.imitate_at=sample" not in o
               for name, o in runs.items() if name != "b/masac/seed0")


def test_a_missing_campaign_file_is_a_clear_error(tmp_path, capsys):
    assert main([str(tmp_path / "nope.yaml"), "--status"]) == 2
    assert "cannot be read" in capsys.readouterr().err


def test_a_folder_without_a_checkpoint_is_set_aside_and_started_again(tmp_path):
    c = load_campaign(write_spec(tmp_path / "c.yaml", 100), out=tmp_path / "out")
    run = c.runs[0]
    assert run_state(run.folder) == TODO
    (run.folder / "metrics").mkdir(parents=True)
    assert run_state(run.folder) == ABORTED
    cmd = command_for(run)
    assert f"hydra.run.dir={run.folder}" in cmd and not run.folder.exists()
    assert (run.folder.parent / "seed0.aborted-1" / "metrics").is_dir()
    (run.folder / "checkpoints").mkdir(parents=True)
    (run.folder / "checkpoints" / "latest.pt").write_bytes(b"")
    assert run_state(run.folder) == INTERRUPTED
    (run.folder / "eval").mkdir()  # the test games' first summary: the panel still to play
    (run.folder / "eval" / "summary.json").write_text(json.dumps({"capture_rate": 0.5}))
    assert run_state(run.folder) == INTERRUPTED
    resume = command_for(run)
    assert f"resume={run.folder}" in resume
    assert "train.max_frames=100" in resume and "env.num_envs=4" not in resume


def _frames(folder: Path) -> int:
    return json.loads((folder / "metrics" / "train_summary.json").read_text())["frames"]


def test_a_killed_campaign_resumes_its_runs_and_skips_finished_ones(tmp_path):
    """Stopped mid-training (SIGTERM, as a scheduler or a closed session does), the same
    command again resumes both runs from their checkpoints; once finished, a third call runs
    nothing; the tournament and the report follow."""
    spec = write_spec(tmp_path / "c.yaml", 10**7)  # (never ends by itself)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "rcmac.campaign", str(spec), "--out", str(out), "--no-report"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    c = load_campaign(spec, out=out)
    deadline = time.time() + 240
    while not all((r.folder / "checkpoints" / "latest.pt").exists() for r in c.runs):
        assert proc.poll() is None and time.time() < deadline, proc.stdout.read()
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    log, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, log
    assert [run_state(r.folder) for r in c.runs] == [INTERRUPTED, INTERRUPTED], log

    write_spec(spec, 400)  # a budget changed in the file applies to the unfinished runs
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("seed0 resumes (pid") == 2 and again.stdout.count("finished (") == 2
    for r in c.runs:
        assert run_state(r.folder) == FINISHED
        assert "resume=" in (out / "logs" / f"a_{r.algorithm}_seed0.log").read_text()
        assert _frames(r.folder) >= 400
        # compacted: the policies kept, the resume checkpoints (the replay) gone
        import torch

        assert not (r.folder / "checkpoints" / "latest.pt").exists()
        assert not list((r.folder / "checkpoints").glob("ckpt_*.pt"))
        final = torch.load(r.folder / "checkpoints" / "final.pt", weights_only=False)
        assert final["kind"] == "policies" and set(final["algorithms"]) == {"hunters", "evader"}
    third = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert third.returncode == 0 and "starts (pid" not in third.stdout and "resumes (pid" not in third.stdout
    assert "2 finished of 2 runs" in third.stdout

    from rcmac.report import write_report
    from rcmac.tournament import write_tournaments

    paths = write_tournaments(c, budgets=("final",))
    t = json.loads(paths[0].read_text())
    assert t["hunter_algorithms"] == ["rcmac", "masac", "scripted intercept", "scripted pursuit"]
    assert t["evader_algorithms"][:2] == ["rcmac", "masac"]
    m = np.asarray(t["crossplay"]["capture_rate"])
    assert m.shape == (4, 5) and ((m >= 0) & (m <= 1)).all()
    assert set(t["run_scores"]) == {"rcmac/seed0", "masac/seed0"}
    mtime = paths[0].stat().st_mtime
    assert write_tournaments(c, budgets=("final",)) == paths  # read back, not replayed
    assert paths[0].stat().st_mtime == mtime
    md = write_report(out).read_text()
    assert "## Tournament" in md and "| hunters \\ evader | rcmac | masac | scripted" in md

    # archived (small), then restored into a fresh folder: finished there, nothing to run
    from rcmac.campaign import archive, restore

    assert archive(c, tmp_path / "kept") == []  # c read the file's first budget: stale
    c = load_campaign(spec, out=out)
    assert archive(c, tmp_path / "kept") == ["a/rcmac/seed0", "a/masac/seed0"]
    size = sum(f.stat().st_size for f in (tmp_path / "kept").rglob("*") if f.is_file())
    assert not list((tmp_path / "kept").rglob("latest.pt")) and size < 5 * 2**20
    fresh = load_campaign(spec, out=tmp_path / "fresh")
    assert restore(fresh, tmp_path / "kept") == ["a/rcmac/seed0", "a/masac/seed0"]
    assert [run_state(r.folder) for r in fresh.runs] == [FINISHED, FINISHED]
    assert restore(fresh, tmp_path / "kept") == []  # never over a run already there
    # of the snapshots, the two per run that the same-wall-time tournament reads are kept,
    # so it can be played on the restored runs
    for r in c.runs:
        kept = sorted(p.name.split("_")[0] for p in
                      (tmp_path / "kept" / "a" / r.algorithm / "seed0" / "snapshots").iterdir())
        assert kept == ["evader", "hunters"]
    (walltime,) = write_tournaments(fresh, budgets=("walltime",))
    assert json.loads(walltime.read_text())["left_out"] == []
    # without an algorithm's snapshots it is not played: that would be no comparison
    shutil.rmtree(fresh.runs[1].folder / "snapshots")
    shutil.rmtree(walltime.parent)
    assert write_tournaments(fresh, budgets=("walltime",)) == []
    assert not walltime.exists()
    # the tournament comes back with its runs: the report of the restored folder has it
    assert (tmp_path / "kept" / "a" / "tournament" / "final" / "tournament.json").exists()
    assert (fresh.out / "a" / "tournament" / "final" / "crossplay.csv").exists()
    md = write_report(tmp_path / "fresh").read_text()
    assert md.startswith("# Results: 2 runs under") and "## Tournament" in md
    # ... and is read back there (the same policies under another folder), not played again,
    played = fresh.out / "a" / "tournament" / "final" / "tournament.json"
    mtime = played.stat().st_mtime_ns
    assert write_tournaments(fresh, budgets=("final",)) == [played]
    assert played.stat().st_mtime_ns == mtime
    # ... until one of its runs holds other policies
    shutil.copy2(fresh.runs[0].folder / "checkpoints" / "final.pt",
                 fresh.runs[1].folder / "checkpoints" / "final.pt")
    assert write_tournaments(fresh, budgets=("final",)) == [played]
    assert played.stat().st_mtime_ns != mtime


def test_status_estimates_the_training_still_to_go_from_the_finished_runs(tmp_path):
    from rcmac.campaign import RUNNING, RunSpec, estimate

    def run(i, scen, algo, state, minutes=None, frames=None):
        folder = tmp_path / scen / algo / f"seed{i}"
        if minutes is not None:  # finished: its training time
            (folder / "eval").mkdir(parents=True)
            (folder / "eval" / "summary.json").write_text(
                json.dumps({"training_wall_time_s": 60.0 * minutes}))
        if frames is not None:  # under way: its last log row and its budget
            (folder / "metrics").mkdir(parents=True)
            (folder / "metrics" / "train.csv").write_text(f"frames,elapsed_s\n{frames},60\n")
            (folder / "config.yaml").write_text("train: {max_frames: 1000}\n")
        return (RunSpec(i, scen, algo, i, (), folder), state, "")

    rows = [run(0, "a", "rcmac", FINISHED, minutes=30), run(1, "a", "rcmac", FINISHED, minutes=50),
            run(2, "a", "masac", FINISHED, minutes=20),
            run(3, "a", "rcmac", INTERRUPTED, frames=250),  # 3/4 of rcmac's 40 min to go
            run(4, "a", "masac", RUNNING, frames=500),      # half of masac's 20
            run(5, "a", "maddpg", TODO),                    # none of its own: a's 33.3 min
            run(6, "c", "rcmac", TODO)]
    lines = estimate(rows, jobs=2)
    want = 30 + 10 + (30 + 50 + 20) / 3  # min
    assert lines[0].startswith(f"a: 3 runs to go, about {want / 60:.1f} h of training, "
                               f"{want / 2:.0f} min at 2 at once")
    assert "3 finished runs' 20-50 min" in lines[0]
    assert lines[1] == "c: 1 run to go; none finished yet, so no estimate"
    assert estimate([r for r in rows if r[1] == FINISHED], jobs=2) == []  # nothing to go
    # one run left is not shared by two jobs: its own 30 min, not 15
    one = estimate([*rows[:3], run(7, "a", "rcmac", INTERRUPTED, frames=250)], jobs=4)
    assert one[0].startswith("a: 1 run to go, about 30 min of training, 30 min at 1 at once")


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(3.5)  # 2, 3, 4, 5
    agg = iqm_ci([[0.1, 0.2, 0.3, 0.9], [0.5, 0.6, 0.7]])
    assert agg.low <= agg.value <= agg.high and agg.runs == 7
    single = iqm_ci([[0.4], [0.6]])  # one run per scenario: nothing to resample
    assert single.value == pytest.approx(0.5) and single.format() == "50.0%"


def test_the_bootstrap_resamples_within_each_scenario():
    """Stratified: a scenario whose runs all score the same contributes no spread, so two
    such scenarios give an interval of zero width, where pooling them would not."""
    agg = iqm_ci([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    assert agg.value == pytest.approx(0.5) and agg.low == agg.high == pytest.approx(0.5)


def test_probability_of_improvement_counts_pairs_and_ties():
    assert probability_of_improvement([[0.9, 0.8]], [[0.1, 0.2]]).value == 1.0
    assert probability_of_improvement([[0.5, 0.5]], [[0.5, 0.5]]).value == 0.5
    # scenario 1: X always better (1.0); scenario 2: X better in 1 of 4 pairs (0.25)
    p = probability_of_improvement([[1.0, 1.0], [0.2, 0.6]], [[0.0, 0.0], [0.5, 0.9]])
    assert p.value == pytest.approx((1.0 + 0.25) / 2)
    assert 0.0 <= p.low <= p.value <= p.high <= 1.0


def test_the_report_says_when_algorithms_ran_different_settings(tmp_path):
    from rcmac.report import differing_settings, find_runs
    from tests.test_report import fake_run

    fake_run(tmp_path, "r", "rcmac", "A", 0, 0.5)
    m = fake_run(tmp_path, "m", "maddpg", "A", 0, 0.5)
    assert differing_settings(find_runs(tmp_path)) == []
    cfg = yaml.safe_load((m / "config.yaml").read_text())
    cfg["train"]["max_minutes"] = 2.0
    (m / "config.yaml").write_text(yaml.safe_dump(cfg))
    lines = differing_settings(find_runs(tmp_path))
    assert len(lines) == 1 and "train.max_minutes" in lines[0]


def test_an_option_added_later_is_the_same_experiment_when_off(tmp_path):
    # a run from before an option existed has no such key; a newer run has it at null (off):
    # one experiment, pooled; the option switched on is another
    from rcmac.report import differing_settings, find_runs
    from tests.test_report import fake_run

    fake_run(tmp_path, "r", "rcmac", "A", 0, 0.5)
    m = fake_run(tmp_path, "m", "maddpg", "A", 0, 0.5)
    cfg = yaml.safe_load((m / "config.yaml").read_text())
    cfg["eval"]["panel_mean_jitter"] = None
    (m / "config.yaml").write_text(yaml.safe_dump(cfg))
    assert differing_settings(find_runs(tmp_path)) == []
    cfg["eval"]["panel_mean_jitter"] = 10.0
    (m / "config.yaml").write_text(yaml.safe_dump(cfg))
    lines = differing_settings(find_runs(tmp_path))
    assert len(lines) == 1 and "eval.panel_mean_jitter" in lines[0]


def _saved_run(folder: Path, overrides, finished: bool, drop: tuple[str, ...] = ()) -> None:
    """A run folder as rcmac-train leaves it, made from ``overrides`` (no training)."""
    from omegaconf import OmegaConf

    from rcmac.api import compose

    cfg = OmegaConf.to_container(compose(list(overrides)), resolve=True)
    for key in drop:  # an option the project gained after the run was made
        *parents, leaf = key.split(".")
        node = cfg
        for p in parents:
            node = node[p]
        del node[leaf]
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump(cfg))
    (folder / "checkpoints").mkdir()
    (folder / "checkpoints" / "latest.pt").write_bytes(b"")
    if finished:
        (folder / "eval").mkdir()
        (folder / "eval" / "summary.json").write_text(json.dumps({"training_wall_time_s": 1}))


def test_a_run_of_another_experiment_is_refused_and_can_be_set_aside(tmp_path, capsys):
    """A finished run made with other settings than the file now gives (an old recipe, a
    budget) is never skipped as if it were the file's: the campaign names it and where it
    differs, starts nothing, and with --set-aside moves it away and starts it again."""
    from rcmac.campaign import STALE, differences, restore, status

    spec = write_spec(tmp_path / "c.yaml", 100)
    out = tmp_path / "out"
    c = load_campaign(spec, out=out)
    run = c.runs[0]
    _saved_run(run.folder, run.overrides, finished=True)
    assert differences(run) == []  # the file's own experiment: skipped as finished
    import shutil

    shutil.rmtree(run.folder)
    _saved_run(run.folder, [*run.overrides, "train.max_frames=999", "env.num_envs=8"],
               finished=True)
    diff = differences(run)
    assert [d.partition(":")[0] for d in diff] == ["env.num_envs", "train.max_frames"]
    assert "999 here, 100 in the file" in diff[1]
    assert status(c)[0][1] == STALE
    assert main([str(spec), "--out", str(out), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert str(run.folder) in err and "env.num_envs: 8 here, 4 in the file" in err
    assert "--set-aside" in err and not (out / "logs").exists()  # nothing started
    assert main([str(spec), "--out", str(out), "--task", "0"]) == 2

    # interrupted: the budget a resume takes from the file does not count; the rest does
    shutil.rmtree(run.folder)
    _saved_run(run.folder, [*run.overrides, "train.max_frames=999"], finished=False)
    assert differences(run) == [] and run_state(run.folder) == INTERRUPTED
    shutil.rmtree(run.folder)
    _saved_run(run.folder, [*run.overrides, "env.num_envs=8"], finished=False)
    assert [d.partition(":")[0] for d in differences(run)] == ["env.num_envs"]
    shutil.rmtree(run.folder)  # an evaluation key the file takes from a preset, not named:
    _saved_run(run.folder, [*run.overrides, "eval.panel_mean_jitter=3"], finished=False)
    assert differences(run) == ["eval.panel_mean_jitter: 3.0 here, 10.0 in the file"]
    shutil.rmtree(run.folder)  # null is a value: an option on here, off in the file
    _saved_run(run.folder, [*run.overrides, "env.num_envs=8",
                            "algo.hunters.residual=intercept"], finished=False)
    assert differences(run)[0] == 'algo.hunters.residual: "intercept" here, null in the file'
    cmd = command_for(run, set_aside=True)
    assert f"hydra.run.dir={run.folder}" in cmd and "resume=" not in " ".join(cmd)
    assert not run.folder.exists()
    assert (run.folder.parent / "seed0.stale-1" / "config.yaml").exists()
    from rcmac.report import find_runs

    problems: list[str] = []
    assert find_runs(out, problems) == [] and problems == []  # the report leaves it out

    # an option added to the project later is absent from an old run's config: the same
    # experiment where the file leaves it at its default, another where the file sets it
    _saved_run(run.folder, run.overrides, finished=True, drop=("algo.hunters.imitate_at",))
    assert differences(run) == []
    masac_evader = load_campaign(write_spec(tmp_path / "c3.yaml", 100, overrides=[
        *TINY, "agent@algo.evader=masac"]), out=tmp_path / "c3").runs[0]
    _saved_run(masac_evader.folder, masac_evader.overrides, finished=True,
               drop=("algo.evader.imitate_at",))  # the default of the group chosen for it
    assert differences(masac_evader) == []
    spec2 = write_spec(tmp_path / "c2.yaml", 100)
    doc = yaml.safe_load(spec2.read_text())
    doc["algorithms"]["rcmac"]["overrides"].append("algo.hunters.imitate_at=sample")
    spec2.write_text(yaml.safe_dump(doc, sort_keys=False))
    run2 = load_campaign(spec2, out=out).runs[0]
    assert differences(run2) == ['algo.hunters.imitate_at: unset here, "sample" in the file']

    # restore leaves an archived run of another experiment out, and says why
    refused: list[str] = []
    fresh = load_campaign(spec2, out=tmp_path / "fresh")
    assert restore(fresh, out, refused) == []
    assert len(refused) == 1 and refused[0].startswith("a/rcmac/seed0: not restored, another experiment")
    assert not fresh.runs[0].folder.exists()
