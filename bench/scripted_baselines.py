"""Capture rates of the scripted hunters against the scripted evaders in A, B, C.

Every pairing of {pure-pursuit, intercept} hunters with {straight-to-target,
potential-field} evaders plays ``--games`` games per scenario, all at once in
one batched ``AUVHuntEnv`` (``num_envs = games``), stepped until every game has
ended (at most ``--max-steps``). The scripted policies are deterministic, so the
games differ only by the start jitter (``--jitter`` metres, uniform on every
start coordinate); the single jitter-free game of each pairing is played too.

Writes JSON to ``bench/results/scripted_baselines.json`` and prints a markdown
table. Reproduce with::

    .venv/bin/python bench/scripted_baselines.py
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch

from rcmac.envs import AUVHuntEnv, Outcome
from rcmac.policies import make_scripted_policy

HUNTERS = {"pursuit": "pure pursuit", "intercept": "intercept"}
EVADERS = {"straight": "straight to T", "potential": "potential field"}
DEFAULT_OUT = Path(__file__).parent / "results" / "scripted_baselines.json"


@torch.no_grad()
def play_games(env: AUVHuntEnv, policy, max_steps: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Play every game of ``env`` once; return each game's outcome and its length.

    The env is stepped until every game has ended; games that ended keep being
    stepped (their first outcome is the one kept), nothing is reset.
    """
    td = env.reset()
    outcome = torch.zeros(env.num_envs, dtype=torch.long)
    steps = torch.zeros(env.num_envs, dtype=torch.long)
    for t in range(1, max_steps + 1):
        td = env.step(policy(td))
        now = td.get(("next", "outcome")).reshape(-1).cpu()
        new = (outcome == int(Outcome.RUNNING)) & (now != int(Outcome.RUNNING))
        outcome[new] = now[new]
        steps[new] = t
        if (outcome != int(Outcome.RUNNING)).all():
            break
        td = env.step_mdp(td)
    return outcome, steps


def summarise(outcome: torch.Tensor, steps: torch.Tensor) -> dict:
    """Rates of every outcome and the steps to capture."""
    n = outcome.numel()
    rates = {o.name.lower(): float((outcome == int(o)).sum()) / n
             for o in Outcome if o != Outcome.RUNNING}
    cap = steps[outcome == int(Outcome.CAPTURED)].double()
    return {
        "games": n,
        **{f"{k}_rate": v for k, v in rates.items()},
        "unfinished_rate": float((outcome == int(Outcome.RUNNING)).sum()) / n,
        "steps_to_capture_mean": float(cap.mean()) if cap.numel() else None,
        "steps_to_capture_median": float(cap.median()) if cap.numel() else None,
        "steps_mean": float(steps.double().mean()),
    }


def run(scenarios, games: int, jitter: float, max_steps: int, seed: int) -> list[dict]:
    rows = []
    for scen in scenarios:
        for hunters in HUNTERS:
            for evader in EVADERS:
                t0 = time.perf_counter()
                env = AUVHuntEnv(scen, num_envs=games, start_jitter=jitter,
                                 max_steps=max_steps, seed=seed)
                policy = make_scripted_policy(env, hunters, evader)
                stats = summarise(*play_games(env, policy, max_steps))
                env0 = AUVHuntEnv(scen, num_envs=1, max_steps=max_steps)
                out0, steps0 = play_games(env0, make_scripted_policy(env0, hunters, evader),
                                          max_steps)
                rows.append({
                    "scenario": scen, "hunters": hunters, "evader": evader, **stats,
                    "jitter0_outcome": Outcome(int(out0[0])).name.lower(),
                    "jitter0_steps": int(steps0[0]),
                    "seconds": round(time.perf_counter() - t0, 2),
                })
                print(f"{scen} {hunters:9s} vs {evader:9s}: capture {stats['captured_rate']:.3f}"
                      f" ({rows[-1]['seconds']} s)", flush=True)
    return rows


def _fmt(x, digits=1):
    return "-" if x is None else f"{x:.{digits}f}"


def markdown_table(rows: list[dict], jitter: float) -> str:
    head = ("| scenario | hunters | evader | capture | escape | collision | timeout "
            "| steps to capture (mean / median) | jitter 0: outcome (steps) |\n"
            "|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        lines.append(
            f"| {r['scenario']} | {HUNTERS[r['hunters']]} | {EVADERS[r['evader']]} "
            f"| {r['captured_rate']:.3f} | {r['escaped_rate']:.3f} | {r['collision_rate']:.3f} "
            f"| {r['timeout_rate']:.3f} "
            f"| {_fmt(r['steps_to_capture_mean'])} / {_fmt(r['steps_to_capture_median'], 0)} "
            f"| {r['jitter0_outcome']} ({r['jitter0_steps']}) |"
        )
    games = rows[0]["games"] if rows else 0
    note = (f"\n{games} games per row, start jitter +-{jitter:g} m (uniform, every start "
            f"coordinate); the last column is the single game without jitter.\n")
    return head + "\n".join(lines) + "\n" + note


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=["A", "B", "C"])
    p.add_argument("--games", type=int, default=500)
    p.add_argument("--jitter", type=float, default=10.0, help="start jitter half-width (m)")
    p.add_argument("--max-steps", type=int, default=1024)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=DEFAULT_OUT)
    p.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads (the tensors are small: one is fastest)")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    rows = run(args.scenarios, args.games, args.jitter, args.max_steps, args.seed)
    result = {
        "config": {"games": args.games, "start_jitter_m": args.jitter,
                   "max_steps": args.max_steps, "seed": args.seed,
                   "scenarios": args.scenarios, "threads": args.threads},
        "machine": {"python": platform.python_version(), "torch": torch.__version__,
                    "device": "cpu", "seconds_total": round(time.perf_counter() - t0, 1)},
        "results": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print()
    print(markdown_table(rows, args.jitter))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
