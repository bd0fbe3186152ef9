"""Time to a result: when the hunters first reach 80% capture against the learned evader.

Reads a sweep of ``rcmac-train ... train.stop_capture_rate=0.8`` runs (``make
bench-capture`` makes one: RCMAC, MADDPG and MASAC in A, 2 seeds, at most 15 minutes
each, about 45 minutes on 2 cores) and writes ``bench/results/time_to_capture.json``:
per run the training time at which the capture rate of the last 200 training episodes
reached the threshold (``time_to_capture_rate_s``, null if never), and what followed.

Usage: ``python bench/time_to_capture.py [SWEEP_DIR]`` (default ``results/time_to_80``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml

OUT = Path(__file__).resolve().parent / "results" / "time_to_capture.json"


def main() -> None:
    sweep = Path(sys.argv[1] if len(sys.argv) > 1 else "results/time_to_80")
    rows = []
    for run in sorted(p for p in sweep.iterdir() if (p / "metrics" / "train_summary.json")
                      .exists()):
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        s = json.loads((run / "metrics" / "train_summary.json").read_text())
        test = run / "eval" / "summary.json"
        e = json.loads(test.read_text()) if test.exists() else {}
        rows.append({
            "run": run.name, "algorithm": cfg["algo"]["hunters"]["name"], "seed": cfg["seed"],
            "scenario": cfg["scenario"]["name"],
            "stop_capture_rate": cfg["train"]["stop_capture_rate"],
            "time_to_capture_rate_s": s.get("time_to_capture_rate_s"),
            "wall_time_s": s["wall_time_s"], "episodes": s["episodes"],
            "updates_per_s": s.get("updates_per_s"), "other_share": s.get("other_share"),
            "test_capture_rate": e.get("capture_rate"), "test_episodes": e.get("episodes")})
        r = rows[-1]
        reached = (f"{r['time_to_capture_rate_s']:.0f} s" if r["time_to_capture_rate_s"]
                   is not None else f"not within {r['wall_time_s']:.0f} s")
        print(f"{r['algorithm']:7s} seed {r['seed']}: {reached}; test capture "
              f"{r['test_capture_rate']}")
    if not rows:
        sys.exit(f"{sweep}: no finished runs (metrics/train_summary.json) in it")
    OUT.write_text(json.dumps({"benchmark": "time_to_capture", "sweep": str(sweep),
                               "runs": rows}, indent=2))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
