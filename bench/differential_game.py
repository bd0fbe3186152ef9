"""RCMAC on the differential "max of two quadratics" game (docs/algorithm.md#differential-game) over several seeds.

Writes ``bench/results/differential_game.json`` with, per seed, the final
deterministic return, both agents' action means and rho's predictions, and the
share of seeds that reached the global optimum (return > 9, both means near 5).

Usage: ``python bench/differential_game.py [--seeds 0 1 2 3 4]``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from rcmac.training.differential_game import train_differential_game

OUT = Path(__file__).resolve().parent / "results" / "differential_game.json"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--episodes", type=int, default=2500)
    p.add_argument("--out", default=str(OUT))
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = []
    for seed in args.seeds:
        r = train_differential_game(seed, args.episodes)
        r.pop("history", None)
        r["global_optimum"] = bool(r["success"] and all(abs(m - 5) < 1 for m in r["action_means"]))
        rows.append(r)
        print(f"seed {seed}: return {r['return']:.3f} means {r['action_means']} "
              f"global optimum {r['global_optimum']} ({r['seconds']:.0f} s)", flush=True)
    share = sum(r["global_optimum"] for r in rows) / len(rows)
    out = {"benchmark": "differential_game", "algorithm": "rcmac", "seeds": rows,
           "share_global_optimum": share}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2, default=float))
    print(f"global optimum in {share:.0%} of {len(rows)} seeds; wrote {args.out}")


if __name__ == "__main__":
    main()
