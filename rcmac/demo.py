"""``rcmac-demo``: scripted hunters against a scripted evader, with a picture.

Plays ``--games`` games of each scenario with the intercept hunters against the
potential-field evader, prints the outcome rates and writes the 3-D trajectories
of a few games to ``<out>/trajectories_<scenario>.png``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from rcmac.envs import AUVHuntEnv
from rcmac.evaluation.evaluate import play_test_episodes, write_evaluation
from rcmac.policies import make_scripted_policy


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["A", "B", "C"])
    p.add_argument("--games", type=int, default=200)
    p.add_argument("--hunters", default="intercept", choices=["pursuit", "intercept"])
    p.add_argument("--evader", default="potential", choices=["straight", "potential"])
    p.add_argument("--jitter", type=float, default=10.0, help="start jitter (m)")
    p.add_argument("--out", default=None, help="output folder (default runs/demo_<time>)")
    args = p.parse_args(argv)
    out = Path(args.out or f"runs/demo_{time.strftime('%Y-%m-%d_%H-%M-%S')}")
    torch.manual_seed(0)
    print(f"{args.hunters} hunters vs {args.evader} evader, {args.games} games each, "
          f"start jitter {args.jitter} m")
    for name in args.scenarios:
        env = AUVHuntEnv(name, num_envs=args.games, start_jitter=args.jitter, seed=0)
        policy = make_scripted_policy(env, hunters=args.hunters, evader=args.evader)
        episodes, trajs = play_test_episodes(env, policy, record=3)
        s = write_evaluation(out / name, episodes, trajs, env, figures_dir=out / name)
        print(f"  scenario {name}: capture {s['capture_rate']:.1%}  escape {s['escape_rate']:.1%}"
              f"  collision {s['collision_rate']:.1%}  timeout {s['timeout_rate']:.1%}  "
              f"steps to capture {s['mean_steps_to_capture']}")
    print(f"results and figures in {out.resolve()}")


if __name__ == "__main__":
    main()
