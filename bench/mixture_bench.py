"""The cost of a per-game opponent mixture (``rcmac.policies.MixturePolicy``).

Writes ``bench/results/mixture.json``: milliseconds per call of

* ``training``: 32 games, the evader's side of ``+preset=hunt`` (current policy, three
  scripted evaders, ten pool snapshots of a learned 2x128 actor), members drawn from the
  preset's shares: about half of the 14 members have a game at any step;
* ``crossplay``: 3,600 games, 18 columns of 200 games (one member per column, as
  ``rcmac-crossplay`` and the tournament play them);

each beside ``all_members_ms``, the same members each called once on the whole batch (what
the mixture cost when every member acted on every game), so the ratio is what skipping the
members without games, and acting on a member's own games in large batches, saves.

One torch thread, no gradients (as the collector calls the policy). Usage:
``python bench/mixture_bench.py [--calls 200] [--out bench/results/mixture.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import torch

from rcmac.algorithms import build_algorithms
from rcmac.envs import AUVHuntEnv
from rcmac.policies import EVADER_POLICIES, MixturePolicy, make_scripted_policy

RESULTS = Path(__file__).resolve().parent / "results"


def _per_call_ms(fn, calls: int) -> float:
    fn()
    start = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - start) / calls * 1e3


def _learned_evader(env):
    algo = {"hunters": {"name": "masac", "num_cells": [128, 128]},
            "evader": {"name": "masac", "num_cells": [128, 128]}}
    return build_algorithms(algo, env, torch.device("cpu"))["evader"].policy


def case(name: str, games: int, members: list, weights, calls: int) -> dict:
    env = members[0][1]
    mix = MixturePolicy("evader", [m for m, _ in members], num_envs=games,
                        weights=weights, generator=torch.Generator().manual_seed(0))
    td = make_scripted_policy(env).policies["hunters"](env.reset())
    if weights is None:  # one member per column of games
        mix.assignment = torch.arange(games) // (games // len(members))
    else:
        td["step_count"][:] = 0
        mix(td.clone())  # draw each game's member
        td["step_count"][:] = 5
    in_play = int((torch.bincount(mix.assignment, minlength=len(members)) > 0).sum())
    mixture = _per_call_ms(lambda: mix(td.clone()), calls)
    every = _per_call_ms(lambda: [m(td.clone()) for m, _ in members], calls)
    row = {"case": name, "games": games, "members": len(members), "members_in_play": in_play,
           "mixture_ms": mixture, "all_members_ms": every, "saved": 1 - mixture / every}
    print(f"{name:10s} games={games:5d} members={len(members):2d} in play={in_play:2d}  "
          f"mixture {mixture:7.2f} ms  every member on every game {every:7.2f} ms", flush=True)
    return row


@torch.no_grad()  # as the collector calls its policy
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--out", default=str(RESULTS / "mixture.json"))
    args = parser.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(1)  # as each training run (train.num_threads=1 in the campaign)

    env = AUVHuntEnv("A", num_envs=32, seed=0, start_jitter=20.0)
    learned = _learned_evader(env)
    scripted = [EVADER_POLICIES[n].from_env(env) for n in ("straight", "potential", "evasive")]
    members = [(learned, env), *((s, env) for s in scripted),
               *((_learned_evader(env), env) for _ in range(10))]
    shares = [0.4, 0.2, 0.2, 0.1, *([0.01] * 10)]  # +preset=hunt's evader side, pool full
    rows = [case("training", 32, members, shares, args.calls)]

    env = AUVHuntEnv("A", num_envs=3600, seed=0, start_jitter=20.0)
    cols = [(EVADER_POLICIES[("straight", "potential", "evasive")[k % 3]].from_env(env)
             if k % 2 else _learned_evader(env), env) for k in range(18)]
    rows.append(case("crossplay", 3600, cols, None, max(5, args.calls // 20)))

    out = {"benchmark": "mixture", "torch": torch.__version__,
           "threads": torch.get_num_threads(), "cpus": os.cpu_count(),
           "machine": platform.machine(), "load_average_at_start": os.getloadavg(),
           "results": rows}
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
