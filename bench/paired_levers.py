"""Is a lever better than its baseline? Runs paired by seed, with the A targets counted.

Training runs of the same command differ by seed far more than most levers move them
(docs/training.md#paired-levers), so a lever is judged on runs paired by seed: the baseline
and the lever with the same seeds, on a frame budget with batch-scheduled snapshots and
panels (``train.max_frames``, ``train.snapshot_every_batches``,
``train.panel_every_batches``; a run is then the same on any machine and under any load).
For every cell (the test against the co-trained opponent and each panel cell of
``final.pt`` and ``best.pt``) this writes each seed's pair, the mean difference with its t
interval, the seeds where the lever was above / below / level, and the two-sided Wilcoxon
signed-rank p; and, per arm, how many seeds meet each of scenario A's targets
(docs/training.md#paired-levers) with ``final.pt``'s sampled actions.

Usage::

    python bench/paired_levers.py --base DIR --lever DIR [--label NAME]
        [--out bench/results/paired_levers.json]
    python bench/paired_levers.py --base-row ROW --lever DIR [--hunt bench/results/hunt.json]

``DIR`` holds one ``rcmac-train`` run folder per seed (any names; the seed is read from
each run's ``config.yaml``). Seeds missing from either arm, or whose run has no test
results yet, are named and left out. ``--base-row`` / ``--lever-row`` take an arm from a
row of ``bench/hunt_bench.py``'s JSON instead (its ``--label``): its runs are kept there,
cells and all, so a lever can be judged against a baseline whose run folders are gone
(on a frame budget with batch-scheduled snapshots and panels a run comes out the same
again, so the saved row stands for it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hunt_bench import capture_rates, run_record  # noqa: E402

from rcmac.evaluation.stats import json_safe, mean_ci  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "paired_levers.json"
HUNT = Path(__file__).resolve().parent / "results" / "hunt.json"

# scenario A's targets, final.pt sampled at the scenario's fixed start: (cell, bound, at least)
TARGETS = (
    ("test_vs_cotrained", 0.80, True),
    ("final:hunters_vs_straight@0", 0.95, True),
    ("final:hunters_vs_potential@0", 0.95, True),
    ("final:hunters_vs_evasive@0", 0.95, True),
    ("final:evader_vs_intercept@0", 0.50, False),
)
TARGET_KEYS = [key for key, _, _ in TARGETS] + ["all"]
# the cells printed (every cell goes into the JSON)
SHOWN = ("test_vs_cotrained", "final:hunters_vs_straight@0", "final:hunters_vs_potential@0",
         "final:hunters_vs_potential@10", "final:hunters_vs_evasive@0",
         "final:hunters_vs_evasive@10", "best:hunters_vs_evasive@0",
         "final_mean:hunters_vs_evasive@10", "final:evader_vs_intercept@0",
         "final_mean:evader_vs_intercept@10")


def _by_seed(where: str, records) -> dict[int, dict]:
    """Run records by seed: their cells and frames."""
    runs = {}
    for rec in records:
        if rec["seed"] in runs:
            raise SystemExit(f"{where}: two runs with seed {rec['seed']} "
                             f"({runs[rec['seed']]['run']} and {rec['run']}); keep one per seed")
        runs[rec["seed"]] = {"run": str(rec["run"]), "frames": rec["training_frames"],
                             "cells": {k: v for k, v in capture_rates(rec).items()
                                       if v is not None}}
    return runs


def arm(folder: Path) -> tuple[dict[int, dict], list[str]]:
    """The runs under ``folder`` by seed (their cells and frames), and those left out."""
    if not folder.is_dir():
        raise SystemExit(f"{folder}: no such folder (give the folder that holds the runs)")
    records, left = [], []
    for run in sorted(p for p in folder.iterdir() if (p / "config.yaml").exists()):
        rec = run_record(run)
        if rec is None:
            left.append(f"{run} (no eval/summary.json yet)")
            continue
        records.append(rec)
    return _by_seed(str(folder), records), left


def saved_arm(hunt: Path, row: str) -> dict[int, dict]:
    """The runs of row ``row`` of ``bench/hunt_bench.py``'s JSON ``hunt``, by seed."""
    rows = json.loads(hunt.read_text()) if hunt.exists() else {}
    if row not in rows:
        close = [k for k in rows if row.lower() in k.lower()]
        raise SystemExit(f"{hunt}: no row {row!r}"
                         + (f"; rows containing it: {close}" if close else
                            f" (it has {len(rows)} rows; bench/hunt_bench.py --label names them)"))
    return _by_seed(f"{hunt} row {row!r}", rows[row]["runs"])


def wilcoxon_p(diffs: list[float]) -> float | None:
    """Two-sided Wilcoxon signed-rank p of the paired differences (None: all level)."""
    if not any(d != 0 for d in diffs):
        return None
    from scipy import stats

    return float(stats.wilcoxon(diffs, zero_method="zsplit").pvalue)


def targets_met(c: dict[str, float]) -> dict[str, bool | None]:
    met = {}
    for key, bound, at_least in TARGETS:
        v = c.get(key)
        met[key] = None if v is None else (v >= bound if at_least else v <= bound)
    values = list(met.values())
    met["all"] = None if None in values else all(values)
    return met


def compare(base: dict[int, dict], lever: dict[int, dict]) -> dict:
    seeds = sorted(set(base) & set(lever))
    result = {"seeds": seeds,
              "frames": {"base": [base[s]["frames"] for s in seeds],
                         "lever": [lever[s]["frames"] for s in seeds]},
              "unpaired": {"base": sorted(set(base) - set(lever)),
                           "lever": sorted(set(lever) - set(base))},
              "cells": {}, "targets": {}}
    keys = sorted(set.intersection(*[set(base[s]["cells"]) & set(lever[s]["cells"])
                                     for s in seeds])) if seeds else []
    for key in keys:
        b = [base[s]["cells"][key] for s in seeds]
        x = [lever[s]["cells"][key] for s in seeds]
        d = [xi - bi for xi, bi in zip(x, b, strict=True)]
        ci = mean_ci(d, bounds=(-1.0, 1.0))
        result["cells"][key] = {
            "base": b, "lever": x, "base_mean": sum(b) / len(b), "lever_mean": sum(x) / len(x),
            "difference_mean": ci.mean, "difference_ci95": [ci.low, ci.high],
            "above": sum(v > 0 for v in d), "below": sum(v < 0 for v in d),
            "level": sum(v == 0 for v in d), "wilcoxon_p": wilcoxon_p(d)}
    for name, runs in (("base", base), ("lever", lever)):
        met = [targets_met(runs[s]["cells"]) for s in seeds]
        result["targets"][name] = {k: sum(bool(m[k]) for m in met)
                                   for k in TARGET_KEYS}
        result["targets"][name]["per_seed_all"] = [m["all"] for m in met]
    return result


def _pct(v: float | None) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f}"


def report(label: str, r: dict) -> str:
    n = len(r["seeds"])
    lines = [f"{label}: {n} seed pair(s) {r['seeds']}",
             f"  frames base {r['frames']['base']}, lever {r['frames']['lever']}"]
    for key in SHOWN:
        c = r["cells"].get(key)
        if c is None:
            continue
        pairs = " ".join(f"{_pct(b)}->{_pct(x)}" for b, x in zip(c["base"], c["lever"],
                                                                   strict=True))
        lo, hi = c["difference_ci95"]
        p = "-" if c["wilcoxon_p"] is None else f"{c['wilcoxon_p']:.2f}"
        lines.append(f"  {key:36s} base {_pct(c['base_mean']):>5s} lever "
                     f"{_pct(c['lever_mean']):>5s} diff {_pct(c['difference_mean']):>5s} "
                     f"[{_pct(lo)}, {_pct(hi)}] +{c['above']}/-{c['below']}/={c['level']} "
                     f"p {p} | {pairs}")
    for name in ("base", "lever"):
        t = r["targets"][name]
        lines.append(f"  A targets met ({name}, of {n}): " + ", ".join(
            f"{k} {t[k]}" for k in TARGET_KEYS))
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for side in ("base", "lever"):
        who = "the baseline's" if side == "base" else "the lever's"
        one = ap.add_mutually_exclusive_group(required=True)
        one.add_argument(f"--{side}", type=Path, help=f"folder of {who} runs")
        one.add_argument(f"--{side}-row", help=f"{who} runs from this row of --hunt")
    ap.add_argument("--hunt", type=Path, default=HUNT,
                    help="bench/hunt_bench.py's JSON, for --base-row and --lever-row")
    ap.add_argument("--label", default=None, help="name of the comparison in the JSON")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    arms, left, names = {}, [], {}
    for side in ("base", "lever"):
        folder, row = getattr(args, side), getattr(args, f"{side}_row")
        if folder is not None:
            arms[side], more = arm(folder)
            left += more
            names[side] = folder.name
        else:
            arms[side] = saved_arm(args.hunt, row)
            names[side] = row
    base, lever = arms["base"], arms["lever"]
    result = compare(base, lever)
    result["base_dir"] = str(args.base) if args.base else f"{args.hunt}: {args.base_row}"
    result["lever_dir"] = str(args.lever) if args.lever else f"{args.hunt}: {args.lever_row}"
    label = args.label or f"{names['lever']} vs {names['base']}"
    if not result["seeds"]:
        raise SystemExit(f"{label}: no seed has a finished run in both arms "
                         f"(base seeds {sorted(base)}, lever seeds {sorted(lever)})")
    out = json.loads(args.out.read_text()) if args.out.exists() else {}
    out[label] = json_safe(result)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2))
    print(report(label, result))
    for what, seeds in result["unpaired"].items():
        if seeds:
            print(f"  left out, no {('lever' if what == 'base' else 'base')} run: "
                  f"{what} seeds {seeds}")
    for one in left:
        print(f"  left out: {one}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
