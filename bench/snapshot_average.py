"""Weight averages of a run's last policy snapshots (uniform, as stochastic weight averaging
does with its iterates: Izmailov et al. 2018), written in the snapshot format, so that
``rcmac-crossplay`` and ``rcmac-eval`` play them like any snapshot.

Every floating-point tensor of the group's saved algorithm (actor, competitor model, critics)
is the mean over the last ``K`` snapshots ``snapshots/<group>_<batch>.pt``; everything else
is the last snapshot's. Usage::

    python bench/snapshot_average.py RUN_DIR [--group hunters] [--last 2 3 5] [--out DIR]
    rcmac-crossplay DIR/hunters_avg5.pt RUN_DIR/checkpoints/final.pt --evaders evasive --games 500

(docs/training.md#evasive-levers: the hunters' skill against the evasive evader comes and
goes between snapshots a minute apart; the average of the last five did not keep it.)
"""

from __future__ import annotations

import argparse
import copy
from pathlib import Path

import torch


def average(files: list[Path], group: str) -> dict:
    """The last file's snapshot with every floating-point tensor of ``group`` averaged."""
    states = [torch.load(f, map_location="cpu", weights_only=False) for f in files]
    out = copy.deepcopy(states[-1])
    algo = out["algorithms"][group]
    for name, value in algo.items():
        if torch.is_tensor(value) and value.is_floating_point():
            algo[name] = torch.stack([s["algorithms"][group][name] for s in states]).mean(0)
    out["averaged_from"] = [f.name for f in files]
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--group", default="hunters", choices=["hunters", "evader"])
    ap.add_argument("--last", type=int, nargs="+", default=[2, 3, 5])
    ap.add_argument("--out", type=Path, default=None, help="default RUN_DIR/averages")
    args = ap.parse_args(argv)
    files = sorted((args.run / "snapshots").glob(f"{args.group}_*.pt"))
    if not files:
        raise SystemExit(f"{args.run}: no snapshots/{args.group}_*.pt (train.snapshot_every_min "
                         "writes them; a compacted campaign run may have none)")
    out = args.out or args.run / "averages"
    out.mkdir(parents=True, exist_ok=True)
    for k in args.last:
        if k > len(files):
            raise SystemExit(f"--last {k}: the run has {len(files)} {args.group} snapshots")
        path = out / f"{args.group}_avg{k}.pt"
        torch.save(average(files[-k:], args.group), path)
        print(f"{path}: {', '.join(f.name for f in files[-k:])}")


if __name__ == "__main__":
    main()
