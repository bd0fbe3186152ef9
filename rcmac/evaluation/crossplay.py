"""Cross-play: every hunter source against every evader source, one capture rate per cell.

A source is a checkpoint or snapshot file (or a run folder: its ``final.pt``), or the name
of a scripted player (hunters ``pursuit``/``intercept``; evaders ``straight``/``potential``/
``evasive``). Each row (one hunter source) plays all evader sources at once: one batched env
holds ``games`` games per column, the evader's side a :class:`~rcmac.policies.MixturePolicy`
with one member per column. The matrix is written as CSV and a heatmap, with its summaries:
final against final, each row's mean and worst case, each column's, and the value of the
zero-sum matrix game (hunters maximise the capture rate, the evaders minimise it) with both
sides' optimal mixtures, by linear programming.

``rcmac-crossplay HUNTERS... --evaders EVADERS... [--games 100] [--out DIR]``
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from rcmac.algorithms import build_algorithm
from rcmac.algorithms.base import GroupSpec
from rcmac.checkpoint import CheckpointError, load_checkpoint
from rcmac.envs.config import make_env, to_plain
from rcmac.envs.groups import EVADER, HUNTERS
from rcmac.envs.params import GameParams, RewardParams
from rcmac.evaluation.evaluate import play_test_episodes
from rcmac.evaluation.metrics import wilson_interval
from rcmac.policies import (
    SCRIPTED_POLICIES,
    JointPolicy,
    MixturePolicy,
)


class Source:
    """One player of a side: a scripted name, or a group's policy from a checkpoint."""

    def __init__(self, spec: str, group: str):
        self.spec, self.group = spec, group
        self.scripted = spec in SCRIPTED_POLICIES[group]
        self.state = None
        if not self.scripted:
            if not Path(spec).exists():
                raise CheckpointError(f"{spec}: neither a scripted {group} "
                                      f"({', '.join(sorted(SCRIPTED_POLICIES[group]))}) nor a file")
            self.state = load_checkpoint(spec)
            if group not in self.state["algorithms"]:
                raise CheckpointError(f"{self.state['path']}: holds no {group!r} policy")

    @property
    def name(self) -> str:
        if self.scripted:
            return self.spec
        p = Path(self.state["path"])
        run = p.parent.parent if p.parent.name in ("checkpoints", "snapshots") else p.parent
        return f"{run.name}/{p.stem}"

    def game(self) -> dict | None:
        """The game's env and scenario config (None for a scripted player)."""
        if self.scripted:
            return None
        cfg = self.state["config"]
        # a setting added after the checkpoint was written is at its default there
        defaults = {"game": dataclasses.asdict(GameParams()),
                    "reward": dataclasses.asdict(RewardParams())}
        return {"env": {k: {**defaults[k], **cfg["env"][k]} for k in ("game", "reward")},
                "scenario": cfg["scenario"]["name"]}

    def policy(self, env):
        if self.scripted:
            return SCRIPTED_POLICIES[self.group][self.spec].from_env(env)
        cfg = OmegaConf.create(self.state["config"])
        algo_cfg = to_plain(cfg.algo)[self.group]
        algo_cfg.pop("checkpoint", None)
        algo = build_algorithm(algo_cfg, GroupSpec.from_env(env, self.group), env.device, env=env)
        algo.load_state_dict(self.state["algorithms"][self.group])
        return algo.policy


def _setting(value):
    """A config value as compared across checkpoints (a tuple default equals its list)."""
    return list(value) if isinstance(value, tuple) else value


def _check_same_game(sources: Sequence[Source]) -> dict:
    games = [(s, s.game()) for s in sources if not s.scripted]
    if not games:
        raise ValueError("cross-play needs at least one checkpoint (the game's settings come "
                         "from it)")
    ref_src, ref = games[0]
    for s, g in games[1:]:
        diff = [k for k in ("scenario",) if g[k] != ref[k]] + [
            f"env.{a}.{b}" for a in ("game", "reward")
            for b in sorted(set(ref["env"][a]) | set(g["env"][a]))
            if _setting(g["env"][a].get(b)) != _setting(ref["env"][a].get(b))]
        if diff:
            raise ValueError(f"{s.spec} and {ref_src.spec} were trained on different games "
                             f"({', '.join(diff)}): their policies cannot meet")
    return {**ref, "config": ref_src.state["config"]}


def matrix_game_value(m: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Value of the zero-sum game where rows maximise ``m`` and columns minimise it, with
    both optimal mixed strategies (linear programs, scipy's HiGHS)."""
    from scipy.optimize import linprog

    r, c = m.shape
    # rows: max v s.t. x^T m[:, j] >= v for all j, sum x = 1, x >= 0
    res = linprog(np.r_[np.zeros(r), -1.0], A_ub=np.c_[-m.T, np.ones(c)], b_ub=np.zeros(c),
                  A_eq=np.r_[np.ones(r), 0.0][None], b_eq=[1.0],
                  bounds=[(0, None)] * r + [(None, None)], method="highs")
    cols = linprog(np.r_[np.zeros(c), 1.0], A_ub=np.c_[m, -np.ones(r)], b_ub=np.zeros(r),
                   A_eq=np.r_[np.ones(c), 0.0][None], b_eq=[1.0],
                   bounds=[(0, None)] * c + [(None, None)], method="highs")
    return float(-res.fun) + 0.0, res.x[:r], cols.x[:c]


@torch.no_grad()
def crossplay(hunters: Sequence[str], evaders: Sequence[str], *, games: int = 100,
              seed: int = 12345, start_jitter: float = 0.0, deterministic: bool = False,
              device: str = "cpu") -> dict:
    """The capture-rate matrix (rows hunters, columns evaders) and its summaries."""
    rows = [Source(s, HUNTERS) for s in hunters]
    cols = [Source(s, EVADER) for s in evaders]
    game = _check_same_game([*rows, *cols])
    cfg = game["config"]
    scenario = {**cfg["scenario"], "start_jitter": float(start_jitter)}
    capture = np.zeros((len(rows), len(cols)))
    ci = []
    for i, row in enumerate(rows):
        torch.manual_seed(seed)
        env = make_env(cfg["env"], scenario, seed=seed, num_envs=games * len(cols),
                       device=device, compile_step=False)
        evader = MixturePolicy(EVADER, [c.policy(env) for c in cols], num_envs=env.num_envs,
                               device=env.device)
        evader.assignment = torch.arange(env.num_envs, device=env.device) // games
        eps, _ = play_test_episodes(env, JointPolicy({HUNTERS: row.policy(env),
                                                      EVADER: evader}),
                                    deterministic=deterministic, record=0)
        ci.append([])
        for j in range(len(cols)):
            k = sum(e.captured for e in eps[j * games:(j + 1) * games])
            capture[i, j] = k / games
            ci[-1].append(list(wilson_interval(k, games)))
    value, x, y = matrix_game_value(capture)
    learned_r = [i for i, r in enumerate(rows) if not r.scripted]
    learned_c = [j for j, c in enumerate(cols) if not c.scripted]
    return {
        "hunters": [r.name for r in rows], "evaders": [c.name for c in cols],
        "games_per_cell": games, "start_jitter": start_jitter, "scenario": game["scenario"],
        "capture_rate": capture.tolist(), "capture_rate_ci95": ci,
        "final_vs_final": (float(capture[learned_r[-1], learned_c[-1]])
                           if learned_r and learned_c else None),
        "hunters_mean": capture.mean(1).tolist(), "hunters_worst": capture.min(1).tolist(),
        "evaders_mean_caught": capture.mean(0).tolist(),
        "evaders_worst_caught": capture.max(0).tolist(),
        "game_value": value, "hunters_mixture": x.tolist(), "evaders_mixture": y.tolist(),
    }


def write_crossplay(result: dict, out: Path) -> Path:
    """``crossplay.json``, ``crossplay.csv`` and ``crossplay.png`` in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "crossplay.json").write_text(json.dumps(result, indent=2))
    with (out / "crossplay.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["hunters \\ evader", *result["evaders"]])
        for name, row in zip(result["hunters"], result["capture_rate"], strict=True):
            w.writerow([name, *(f"{v:.4f}" for v in row)])
    capture_heatmap(np.asarray(result["capture_rate"]), result["hunters"], result["evaders"],
                    f"capture rate, {result['games_per_cell']} games per cell; game value "
                    f"{result['game_value']:.0%}", out / "crossplay.png")
    return out


def capture_heatmap(m: np.ndarray, rows: Sequence[str], cols: Sequence[str], title: str,
                    path: Path, text: Sequence[Sequence[str]] | None = None,
                    cell: tuple[float, float] = (1.1, 0.5), fontsize: int = 8) -> Path:
    """A capture-rate matrix (rows hunters, columns evaders) as a heatmap in ``path``, each
    cell showing ``text[i][j]`` (default: its rate)."""
    from matplotlib.figure import Figure  # no pyplot: the user's backend stays as it is

    fig = Figure(figsize=(1.2 + cell[0] * m.shape[1], 1.0 + cell[1] * m.shape[0]))
    ax = fig.subplots()
    im = ax.imshow(m, vmin=0, vmax=1, cmap="viridis", aspect="auto")
    for (i, j), v in np.ndenumerate(m):
        ax.text(j, i, f"{v:.0%}" if text is None else text[i][j], ha="center", va="center",
                color="w" if v < 0.6 else "k", fontsize=fontsize)
    ax.set_xticks(range(m.shape[1]), cols, rotation=30, ha="right", fontsize=fontsize - 1)
    ax.set_yticks(range(m.shape[0]), rows, fontsize=fontsize - 1)
    ax.set(xlabel="evader", ylabel="hunters")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.04)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return Path(path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="rcmac-crossplay", description=__doc__.split("\n\n")[0])
    p.add_argument("hunters", nargs="+", help="hunter sources: checkpoint/snapshot files, run "
                   "folders, or pursuit / intercept")
    p.add_argument("--evaders", nargs="+", required=True, help="evader sources: files, run "
                   "folders, or straight / potential / evasive")
    p.add_argument("--games", type=int, default=100, help="games per cell (default 100)")
    p.add_argument("--start-jitter", type=float, default=0.0, help="start jitter (m)")
    p.add_argument("--deterministic", action="store_true", help="play the policies' means")
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--out", default="crossplay", help="output folder (default ./crossplay)")
    args = p.parse_args(argv)
    if args.games < 1:
        print("rcmac-crossplay: --games must be >= 1", file=sys.stderr)
        return 2
    try:
        result = crossplay(args.hunters, args.evaders, games=args.games, seed=args.seed,
                           start_jitter=args.start_jitter, deterministic=args.deterministic)
    except (CheckpointError, ValueError) as err:
        print(f"rcmac-crossplay: {err}", file=sys.stderr)
        return 2
    out = write_crossplay(result, Path(args.out))
    width = max(len(h) for h in result["hunters"])
    print(" " * width + "  " + "  ".join(f"{e[-12:]:>12s}" for e in result["evaders"]))
    for name, row in zip(result["hunters"], result["capture_rate"], strict=True):
        print(f"{name:>{width}s}  " + "  ".join(f"{v:12.1%}" for v in row))
    print(f"game value (hunters maximise capture): {result['game_value']:.1%}")
    print(f"wrote {out / 'crossplay.csv'}, crossplay.json, crossplay.png")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
