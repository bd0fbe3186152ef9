"""bench/paired_levers.py: a lever judged against its baseline on runs paired by seed."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _module(name: str = "paired_levers"):
    """One of bench/'s scripts, loaded as a module."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(folder: Path, seed: int, co: float, evasive: float, intercept: float,
         finished: bool = True) -> None:
    """A run folder as rcmac-train leaves it, with the given capture rates."""
    folder.mkdir(parents=True)
    (folder / "config.yaml").write_text(yaml.safe_dump({
        "seed": seed, "scenario": {"name": "a"},
        "algo": {"hunters": {"name": "rcmac"}, "evader": {"name": "rcmac"}}}))
    (folder / "metrics").mkdir()
    (folder / "metrics" / "train_summary.json").write_text(json.dumps({"frames": 1000}))
    if not finished:
        return
    (folder / "eval").mkdir()
    (folder / "eval" / "summary.json").write_text(json.dumps({"capture_rate": co}))
    cell = lambda r: {"episodes": 500, "capture_rate": r}  # noqa: E731
    final = {"hunters_vs_straight@0": cell(1.0), "hunters_vs_potential@0": cell(0.99),
             "hunters_vs_evasive@0": cell(evasive), "evader_vs_intercept@0": cell(intercept),
             "hunters_score": 0.5}
    (folder / "eval" / "panel.json").write_text(json.dumps({"final": final}))


def test_pairs_by_seed_and_counts_the_targets(tmp_path, capsys):
    mod = _module()
    # base: seeds 1-3 (and 5, which the lever lacks); lever: seeds 1-4, seed 4 unfinished
    for seed, eva in ((1, 0.10), (2, 0.50), (3, 0.96), (5, 0.2)):
        _run(tmp_path / "base" / f"s{seed}", seed, 1.0, eva, 0.2)
    for seed, eva in ((1, 0.40), (2, 0.50), (3, 0.98)):
        _run(tmp_path / "lever" / f"s{seed}", seed, 1.0, eva, 0.2 if seed != 3 else 0.9)
    _run(tmp_path / "lever" / "s4", 4, 1.0, 0.0, 0.0, finished=False)
    out = tmp_path / "paired.json"
    mod.main(["--base", str(tmp_path / "base"), "--lever", str(tmp_path / "lever"),
              "--label", "L", "--out", str(out)])
    r = json.loads(out.read_text())["L"]
    assert r["seeds"] == [1, 2, 3]
    assert r["unpaired"] == {"base": [5], "lever": []}
    c = r["cells"]["final:hunters_vs_evasive@0"]
    assert c["base"] == [0.10, 0.50, 0.96] and c["lever"] == [0.40, 0.50, 0.98]
    assert c["difference_mean"] == pytest.approx((0.30 + 0.0 + 0.02) / 3)
    assert (c["above"], c["below"], c["level"]) == (2, 0, 1)
    lo, hi = c["difference_ci95"]
    assert lo < c["difference_mean"] < hi
    # seed 3 meets every target in the base; in the lever its evader is caught too often
    assert r["targets"]["base"]["final:hunters_vs_evasive@0"] == 1
    assert r["targets"]["base"]["all"] == 1 and r["targets"]["lever"]["all"] == 0
    assert r["targets"]["lever"]["final:evader_vs_intercept@0"] == 2
    printed = capsys.readouterr().out
    assert "no eval/summary.json yet" in printed and "base seeds [5]" in printed


def test_refuses_two_runs_of_one_seed_and_no_pairs(tmp_path):
    mod = _module()
    _run(tmp_path / "base" / "a", 1, 1.0, 0.1, 0.1)
    _run(tmp_path / "base" / "b", 1, 1.0, 0.2, 0.1)
    _run(tmp_path / "lever" / "a", 2, 1.0, 0.2, 0.1)
    with pytest.raises(SystemExit, match="two runs with seed 1"):
        mod.main(["--base", str(tmp_path / "base"), "--lever", str(tmp_path / "lever"),
                  "--out", str(tmp_path / "o.json")])
    (tmp_path / "base" / "b" / "config.yaml").unlink()
    with pytest.raises(SystemExit, match="no seed has a finished run in both arms"):
        mod.main(["--base", str(tmp_path / "base"), "--lever", str(tmp_path / "lever"),
                  "--out", str(tmp_path / "o.json")])
    with pytest.raises(SystemExit, match="no such folder"):
        mod.main(["--base", str(tmp_path / "nope"), "--lever", str(tmp_path / "lever")])


def test_an_arm_from_a_saved_hunt_bench_row(tmp_path, capsys):
    """A baseline whose run folders are gone is read from bench/hunt_bench.py's JSON."""
    mod = _module()
    hunt_bench = _module("hunt_bench")
    for seed, eva in ((1, 0.10), (2, 0.50)):
        _run(tmp_path / "base" / f"s{seed}", seed, 1.0, eva, 0.2)
        _run(tmp_path / "lever" / f"s{seed}", seed, 1.0, eva + 0.2, 0.2)
    hunt = tmp_path / "hunt.json"
    hunt_bench.main([str(tmp_path / "base" / "s1"), str(tmp_path / "base" / "s2"),
                     "--label", "saved base", "--out", str(hunt)])
    out = tmp_path / "paired.json"
    mod.main(["--base", str(tmp_path / "base"), "--lever", str(tmp_path / "lever"),
              "--label", "folders", "--out", str(out)])
    mod.main(["--base-row", "saved base", "--hunt", str(hunt), "--lever",
              str(tmp_path / "lever"), "--label", "row", "--out", str(out)])
    r = json.loads(out.read_text())
    assert r["row"]["cells"] == r["folders"]["cells"]
    assert r["row"]["targets"] == r["folders"]["targets"]
    assert r["row"]["cells"]["final:hunters_vs_evasive@0"]["base"] == [0.10, 0.50]
    with pytest.raises(SystemExit, match="no row 'base'; rows containing it: \\['saved base'\\]"):
        mod.main(["--base-row", "base", "--hunt", str(hunt), "--lever",
                  str(tmp_path / "lever"), "--out", str(out)])
    with pytest.raises(SystemExit):  # a folder and a row for one arm: argparse refuses
        mod.main(["--base", str(tmp_path / "base"), "--base-row", "saved base",
                  "--hunt", str(hunt), "--lever", str(tmp_path / "lever"), "--out", str(out)])
    capsys.readouterr()


def test_more_seeds_appended_to_a_saved_row(tmp_path, capsys, monkeypatch):
    """hunt_bench --append: a row grows by new seeds after its first runs' folders are gone."""
    hunt_bench = _module("hunt_bench")
    hunt = tmp_path / "hunt.json"
    monkeypatch.chdir(tmp_path)
    _run(tmp_path / "s1", 1, 1.0, 0.10, 0.2)
    hunt_bench.main([str(tmp_path / "s1"), "--label", "arm", "--out", str(hunt)])
    shutil.rmtree(tmp_path / "s1")
    _run(tmp_path / "s2", 2, 0.5, 0.30, 0.2)
    # the second time s2 is read again, not added twice, though typed another way
    for spelling in (str(tmp_path / "s2"), "./s2/"):
        hunt_bench.main([spelling, "--label", "arm", "--out", str(hunt), "--append"])
    row = json.loads(hunt.read_text())["arm"]
    assert [r["seed"] for r in row["runs"]] == [1, 2]
    assert row["summary"]["final:hunters_vs_evasive@0"]["seeds"] == [0.10, 0.30]
    assert row["summary"]["test_vs_cotrained"]["mean"] == pytest.approx(0.75)
    hunt_bench.main([str(tmp_path / "s2"), "--label", "arm", "--out", str(hunt)])
    assert [r["seed"] for r in json.loads(hunt.read_text())["arm"]["runs"]] == [2]  # replaced
    capsys.readouterr()
