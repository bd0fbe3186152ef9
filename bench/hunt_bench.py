"""Does it hunt? Fixed-opponent results of a set of training runs, every seed shown.

Reads run folders of ``rcmac-train`` (each with ``eval/summary.json`` and, with
``eval.panel=true``, ``eval/panel.json``), groups them by what was trained (scenario,
each group's algorithm, the label given with ``--label``), and writes one JSON file:
per run the test capture rate against its co-trained opponent and every panel cell
(final.pt and best.pt) with 95% Wilson intervals, the panel's score over training
(``metrics/panel.jsonl``), the time to 80% training capture and to a panel score of 0.8;
per group of runs the mean over seeds beside every seed's value.

Usage::

    python bench/hunt_bench.py RUN_DIR... [--label NAME] [--out bench/results/hunt.json]
    python bench/hunt_bench.py NEW_RUN_DIR... --label NAME --append   # more seeds in a row

``make bench-hunt`` trains the fixed-opponent case in A (hunters alone against the
scripted evaders, RCMAC and MASAC, 3 seeds) and the self-play recipe, then calls this.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path

import yaml

OUT = Path(__file__).resolve().parent / "results" / "hunt.json"


def _read(path: Path):
    return json.loads(path.read_text()) if path.exists() else None


def _first(rows, key, at_least):
    for r in rows:
        if r.get(key) is not None and r[key] >= at_least:
            return r["elapsed_s"]
    return None


def run_record(run: Path) -> dict | None:
    summary = _read(run / "eval" / "summary.json")
    if summary is None:
        return None
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    train = _read(run / "metrics" / "train_summary.json") or {}
    panel = _read(run / "eval" / "panel.json") or {}
    curve = []
    if (run / "metrics" / "panel.jsonl").exists():
        for line in (run / "metrics" / "panel.jsonl").read_text().splitlines():
            row = json.loads(line)
            curve.append({k: row.get(k) for k in ("elapsed_s", "frames", "episodes", "score",
                                                  "hunters_score", "evader_score")})
    algo = cfg["algo"]
    return {
        "run": str(run), "scenario": cfg["scenario"]["name"], "seed": cfg["seed"],
        "hunters": algo["hunters"]["name"] + (" (frozen)" if algo["hunters"].get("frozen")
                                              else ""),
        "evader": algo["evader"]["name"] + (" (frozen)" if algo["evader"].get("frozen")
                                            else ""),
        "training_wall_time_s": train.get("wall_time_s"),
        "training_frames": train.get("frames"), "training_episodes": train.get("episodes"),
        "training_capture_rate_last_200": train.get("capture_rate"),
        "time_to_training_capture_80_s": train.get("time_to_capture_rate_s"),
        "time_to_panel_hunters_score_80_s": _first(curve, "hunters_score", 0.8),
        "test_vs_cotrained": {k: summary.get(k) for k in ("episodes", "capture_rate",
                                                           "capture_rate_ci95",
                                                           "escape_rate", "timeout_rate")},
        "panel": {which: {k: v for k, v in cells.items()} for which, cells in panel.items()},
        "panel_curve": curve,
    }


def capture_rates(record: dict) -> dict[str, float | None]:
    """Every capture rate of one run record: ``test_vs_cotrained`` and ``WHICH:CELL`` of its
    panel (``final:hunters_vs_evasive@0``, ...)."""
    out = {"test_vs_cotrained": record["test_vs_cotrained"]["capture_rate"]}
    for which, results in record["panel"].items():
        for key, cell in results.items():
            if isinstance(cell, dict) and "capture_rate" in cell:
                out[f"{which}:{key}"] = cell["capture_rate"]
    return out


def aggregate(records: list[dict]) -> dict:
    """Mean over seeds of every rate, beside each seed's value."""
    cells: dict[str, list] = {}
    for r in records:
        for key, rate in capture_rates(r).items():
            cells.setdefault(key, []).append(rate)
    out = {}
    for key, values in cells.items():
        vals = [v for v in values if v is not None]
        out[key] = {"seeds": values, "mean": sum(vals) / len(vals) if vals else math.nan}
    return out


def _same_folder(run: str) -> str:
    """One spelling of a run folder, so `results/x/seed1/`, `./results/x/seed1` and its
    absolute path are the same run (relative paths are read from the current directory)."""
    return os.path.abspath(run)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--label", default=None, help="name of this set of runs in the JSON")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--append", action="store_true",
                    help="add these runs to the label's saved row (kept: its runs from other "
                         "folders, whose folders may be gone) instead of replacing it")
    args = ap.parse_args(argv)
    records, missing = [], []
    for run in args.runs:
        rec = run_record(run)
        (records if rec else missing).append(rec or str(run))
    groups: dict[str, list] = {}
    for r in records:
        key = args.label or f"{r['scenario']}: hunters {r['hunters']} vs evader {r['evader']}"
        groups.setdefault(key, []).append(r)
    result = _read(args.out) or {}
    for key, recs in groups.items():
        if args.append:  # the saved row's runs, less those read again from their folders now
            new = {_same_folder(r["run"]) for r in recs}
            recs[:0] = [r for r in result.get(key, {}).get("runs", [])
                        if _same_folder(r["run"]) not in new]
        result[key] = {"runs": recs, "summary": aggregate(recs)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    for key, recs in groups.items():
        print(f"{key}: {len(recs)} run(s)")
        for cell, v in result[key]["summary"].items():
            seeds = ", ".join("-" if s is None else f"{s:.1%}" for s in v["seeds"])
            print(f"  {cell:40s} mean {v['mean']:6.1%}  seeds [{seeds}]")
    if missing:
        print("unfinished (no eval/summary.json), left out: " + ", ".join(missing))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
