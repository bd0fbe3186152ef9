"""The cross-algorithm tournament of a campaign (docs/results.md#tournament).

In each scenario every finished run's hunters play every finished run's evader (and the
scripted panel) by cross-play (:mod:`rcmac.evaluation.crossplay`): the run-by-run capture
matrix, then the algorithm-by-algorithm matrix (each cell the mean over the seed pairs of
one hunter algorithm and one evader algorithm, with the value of that block as a zero-sum
matrix game: the hunters picking among their algorithm's seeds, the evader among its own)
and each run's scores (its hunters' mean capture rate against the other algorithms'
evaders and against the scripted evaders; its evader's against the other algorithms'
hunters and the scripted hunters). Self-play pairs are the diagonal.

Two budgets: ``final`` plays each run's ``final.pt`` (the same number of frames for every
algorithm, the campaign's primary budget); ``walltime`` plays each run's policy snapshots
at the same wall time for all, the training time of the scenario's fastest run (a snapshot
no later than it; runs keep one a minute).

Each result is written to ``OUT/<scenario>/tournament/<budget>/`` (crossplay.csv, .json,
.png from cross-play, and tournament.json, algorithms.png); a tournament already played on
the same policies (the same checkpoints' bytes) is read back instead of played again.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

SCRIPTED_HUNTERS = ("intercept", "pursuit")
SCRIPTED_EVADERS = ("straight", "potential", "evasive")


def _finished(campaign, scenario: str):
    """The scenario's runs that are finished (tested, with a final.pt)."""
    from rcmac.training.rundir import run_finished

    return [r for r in campaign.runs if r.scenario == scenario and run_finished(r.folder)
            and (r.folder / "checkpoints" / "final.pt").exists()]


def snapshot_at(folder: Path, group: str, seconds: float) -> Path | None:
    """The run's newest snapshot of ``group`` taken at most ``seconds`` into training."""
    import torch

    best = None
    for f in sorted((folder / "snapshots").glob(f"{group}_*.pt")):
        t = torch.load(f, map_location="cpu", weights_only=False).get("elapsed_s")
        if t is not None and t <= seconds:
            best = f
    return best


def training_seconds(folder: Path) -> float | None:
    """A finished run's seconds of training (``eval/summary.json``), None if unknown."""
    try:
        return float(json.loads((folder / "eval" / "summary.json").read_text())
                     ["training_wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def sources(runs, budget: str) -> tuple[list, list, dict]:
    """The hunter and evader sources ``(label, algorithm, spec)`` of a budget, and notes."""
    notes: dict = {}
    if budget == "final":
        picks = {r: (str(r.folder / "checkpoints" / "final.pt"),) * 2 for r in runs}
    else:
        times = {r: training_seconds(r.folder) for r in runs}
        t = min(v for v in times.values() if v is not None)
        notes["wall_time_s"] = t
        picks, left_out = {}, []
        for r in runs:
            h, e = snapshot_at(r.folder, "hunters", t), snapshot_at(r.folder, "evader", t)
            if h is None or e is None:
                left_out.append(r.name)
                continue
            picks[r] = (str(h), str(e))
        notes["left_out"] = left_out
    hunters = [(f"{r.algorithm}/seed{r.seed}", r.algorithm, picks[r][0]) for r in picks]
    evaders = [(f"{r.algorithm}/seed{r.seed}", r.algorithm, picks[r][1]) for r in picks]
    hunters += [(f"scripted {s}", f"scripted {s}", s) for s in SCRIPTED_HUNTERS]
    evaders += [(f"scripted {s}", f"scripted {s}", s) for s in SCRIPTED_EVADERS]
    return hunters, evaders, notes


def summarize(result: dict, hunters: list, evaders: list) -> dict:
    """The algorithm matrix, its block values and each run's scores from a cross-play."""
    from rcmac.evaluation.crossplay import matrix_game_value

    m = np.asarray(result["capture_rate"])
    h_algo = [a for _, a, _ in hunters]
    e_algo = [a for _, a, _ in evaders]
    algos_h = list(dict.fromkeys(h_algo))
    algos_e = list(dict.fromkeys(e_algo))
    mean = np.zeros((len(algos_h), len(algos_e)))
    value = np.zeros_like(mean)
    for i, a in enumerate(algos_h):
        rows = [k for k, x in enumerate(h_algo) if x == a]
        for j, b in enumerate(algos_e):
            cols = [k for k, x in enumerate(e_algo) if x == b]
            block = m[np.ix_(rows, cols)]
            mean[i, j] = block.mean()
            value[i, j] = matrix_game_value(block)[0]
    scores = defaultdict(dict)
    learned_e = [k for k, a in enumerate(e_algo) if not a.startswith("scripted")]
    learned_h = [k for k, a in enumerate(h_algo) if not a.startswith("scripted")]
    scripted_e = [k for k, a in enumerate(e_algo) if a.startswith("scripted")]
    scripted_h = [k for k, a in enumerate(h_algo) if a.startswith("scripted")]
    for i, (label, a, _) in enumerate(hunters):
        if a.startswith("scripted"):
            continue
        others = [k for k in learned_e if e_algo[k] != a]
        scores[label].update({
            "algorithm": a,
            "hunters_vs_other_algorithms": float(m[i, others].mean()) if others else None,
            "hunters_vs_all_learned": float(m[i, learned_e].mean()) if learned_e else None,
            "hunters_vs_scripted": float(m[i, scripted_e].mean()),
            "hunters_worst": float(m[i].min()),
        })
    for j, (label, a, _) in enumerate(evaders):
        if a.startswith("scripted"):
            continue
        others = [k for k in learned_h if h_algo[k] != a]
        scores[label].update({
            "algorithm": a,
            "evader_caught_by_other_algorithms": float(m[others, j].mean()) if others else None,
            "evader_caught_by_scripted": float(m[scripted_h, j].mean()),
            "evader_worst": float(m[:, j].max()),
        })
    return {"hunter_algorithms": algos_h, "evader_algorithms": algos_e,
            "algorithm_capture_rate": mean.tolist(), "algorithm_game_value": value.tolist(),
            "run_scores": dict(scores)}


def plot_algorithms(summary: dict, path: Path, title: str) -> Path:
    """The algorithm matrix as a heatmap, each cell with its block's game value."""
    from rcmac.evaluation.crossplay import capture_heatmap

    m = np.asarray(summary["algorithm_capture_rate"])
    v = np.asarray(summary["algorithm_game_value"])
    text = [[f"{m[i, j]:.0%}\n(value {v[i, j]:.0%})" for j in range(m.shape[1])]
            for i in range(m.shape[0])]
    return capture_heatmap(m, summary["hunter_algorithms"], summary["evader_algorithms"],
                           title, path, text=text, cell=(1.3, 0.6), fontsize=8)


def _fingerprint(spec: str, root: Path) -> str:
    """A source as the tournament's key holds it: a scripted player by name, a checkpoint by
    its path under the campaign's folder and a hash of its bytes, so that a tournament is
    read back (after ``rcmac-campaign --restore``, under another spelling of the folder)
    only when it was played on these very policies."""
    import hashlib

    path = Path(spec)
    if not path.is_file():
        return spec
    try:
        where = path.resolve().relative_to(Path(root).resolve()).as_posix()
    except ValueError:
        where = path.as_posix()
    return f"{where}@{hashlib.sha256(path.read_bytes()).hexdigest()[:16]}"


def play_tournament(campaign, scenario: str, budget: str = "final", games: int | None = None,
                    start_jitter: float | None = None) -> Path | None:
    """Play (or read back) one scenario's tournament; the path of its tournament.json."""
    from rcmac.evaluation.crossplay import crossplay, write_crossplay

    runs = _finished(campaign, scenario)
    if len({r.algorithm for r in runs}) < 1:
        return None
    cfg = campaign.tournament
    games = int(games if games is not None else cfg.get("games", 200))
    jitter = float(start_jitter if start_jitter is not None else cfg.get("start_jitter", 0.0))
    hunters, evaders, notes = sources(runs, budget)
    if not [h for h in hunters if not h[1].startswith("scripted")]:
        return None
    missing = sorted({r.algorithm for r in runs} - {a for _, a, _ in hunters})
    if missing:  # a comparison of the algorithms with one of them absent is none
        print(f"tournament {scenario} ({budget}): not played: no run of {', '.join(missing)} "
              f"has a policy snapshot that early (left out: {', '.join(notes['left_out'])}; "
              "an archived run keeps the snapshots of its campaign's same-wall-time tournament "
              "alone, docs/sweeps.md#campaigns)", flush=True)
        return None
    out = campaign.out / scenario / "tournament" / budget
    done = out / "tournament.json"
    key = {"hunters": [_fingerprint(s, campaign.out) for *_, s in hunters],
           "evaders": [_fingerprint(s, campaign.out) for *_, s in evaders],
           "games": games, "start_jitter": jitter}
    if done.exists():
        old = json.loads(done.read_text())
        if old.get("key") == key:
            return done
    print(f"tournament {scenario} ({budget}): {len(hunters)} hunter teams x {len(evaders)} "
          f"evaders, {games} games each", flush=True)
    result = crossplay([s for *_, s in hunters], [s for *_, s in evaders], games=games,
                       start_jitter=jitter)
    result["hunters"] = [lab for lab, *_ in hunters]
    result["evaders"] = [lab for lab, *_ in evaders]
    write_crossplay(result, out)
    summary = summarize(result, hunters, evaders)
    plot_algorithms(summary, out / "algorithms.png",
                    f"scenario {scenario.upper()}, {budget}: capture rate per algorithm pair "
                    f"(mean over seed pairs, {games} games each)")
    done.write_text(json.dumps({"key": key, "scenario": scenario, "budget": budget,
                                **notes, **summary, "crossplay": result}, indent=2))
    return done


def write_tournaments(campaign, only: set[str] | None = None,
                      budgets: tuple[str, ...] = ("final", "walltime")) -> list[Path]:
    """Every scenario's tournaments (of the scenarios in ``only``)."""
    paths = []
    for s in campaign.scenarios():
        if only is not None and s not in only:
            continue
        for b in budgets:
            p = play_tournament(campaign, s, b)
            if p is not None:
                paths.append(p)
    return paths
