"""``rcmac-report SWEEP_DIR``: the results report of a sweep (docs/results.md).

Reads every run folder under ``SWEEP_DIR`` (a folder with ``config.yaml`` and
``eval/summary.json``, as ``rcmac-train`` writes; ``--multirun`` sweeps nest them), groups
the runs by algorithm and scenario, and writes ``SWEEP_DIR/report/``:

* ``report.md``: per algorithm x scenario, the test capture and escape rates, steps to
  capture, first-capture episode in training, training episodes, frames and updates, as
  mean with a 95% confidence interval across seeds (:mod:`rcmac.evaluation.stats`); each
  learned team against the scripted opponents; the budget; every run.
* ``report.json``: the same numbers.
* ``fig11_rcmac_vs_maddpg_C.png`` (team reward, reward per step, steps over training),
  ``fig12_capture_rate.png`` (capture rate over training in A, B, C) and
  ``fig13_competitor_model.png`` (the hunters' model of the evader's action beside the
  evader's actual mean, over training): the paper's Figures 11-13.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # not pyplot: the user's backend stays as it is
from omegaconf import OmegaConf

from rcmac.envs.groups import GROUPS
from rcmac.envs.rules import Outcome
from rcmac.evaluation.curves import read_episodes, smooth
from rcmac.evaluation.stats import MeanCI, band, json_safe, mean_ci

ORDER = ["rcmac", "maddpg", "masac", "rcmac (adversarial)"]
COLOURS = {"rcmac": "#1b9e77", "maddpg": "#d95f02", "masac": "#7570b3",
           "rcmac (adversarial)": "#66a61e"}
SCENARIOS = ("A", "B", "C")
#: the panel's cells in the order of docs/training.md#the-panel
PANEL_ORDER = {"hunters_vs_straight": 0, "hunters_vs_potential": 1, "hunters_vs_evasive": 2,
               "evader_vs_intercept": 3, "evader_vs_pursuit": 4}


@dataclass
class Run:
    """One finished training run, as read from its folder."""

    path: Path
    label: str
    scenario: str
    seed: int
    cfg: dict
    summary: dict
    train: dict = field(default_factory=dict)
    _csv: dict = field(default_factory=dict, repr=False)

    def _read(self, name: str) -> dict[str, np.ndarray]:
        if name not in self._csv:  # each file parsed once per report
            f = self.path / "metrics" / name
            self._csv[name] = read_episodes(f) if f.exists() else {}
        return self._csv[name]

    def episodes(self) -> dict[str, np.ndarray]:
        """``metrics/episodes.csv``: one entry per training episode."""
        return self._read("episodes.csv")

    def log(self) -> dict[str, np.ndarray]:
        """``metrics/train.csv``: one entry per log row."""
        return self._read("train.csv")

    def test_panel(self, which: str = "final") -> dict[str, float]:
        """``eval/panel.json`` (``eval.panel=true``): the capture rate of each cell of the
        fixed-opponent test panel at the fixed start (``hunters_vs_straight``,
        ``evader_vs_intercept``, ...) for ``final.pt`` or ``best.pt``; {} without it."""
        if "panel.json" not in self._csv:  # parsed once per report, as the CSV files
            f = self.path / "eval" / "panel.json"
            self._csv["panel.json"] = json.loads(f.read_text()) if f.exists() else {}
        cells = self._csv["panel.json"].get(which) or {}
        return {k[:-2]: v["capture_rate"] for k, v in cells.items()
                if k.endswith("@0") and isinstance(v, dict) and "capture_rate" in v}


def label_of(cfg: dict) -> str:
    """``rcmac``, ``maddpg``, ...; ``hunters X vs evader Y`` when the groups differ; RCMAC's
    non-default ``competitor_mode`` in brackets."""
    names = []
    for g in GROUPS:
        a = cfg.get("algo", {}).get(g, {})
        name = a.get("name", "?")
        if name == "rcmac" and a.get("competitor_mode", "paper") != "paper":
            name += f" ({a['competitor_mode']})"
        names.append(name)
    return names[0] if names[0] == names[1] else f"hunters {names[0]} vs evader {names[1]}"


#: config keys that do not make a run another experiment (its seed aside)
NOT_THE_EXPERIMENT = ("seed", "run_dir", "resume", "logger", "train.progress", "hydra",
                      "eval.trajectories", "train.checkpoint_every_min",
                      "train.checkpoint_every_batches", "train.keep_checkpoints",
                      "train.log_every_batches")


def _read_run(path: Path) -> Run:
    """One finished run folder; ``ValueError`` naming the file that is wrong."""
    def load_json(f: Path) -> dict:
        try:
            data = json.loads(f.read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"{f}: unreadable ({type(err).__name__}: {err})") from err
        if not isinstance(data, dict):
            raise ValueError(f"{f}: not a JSON object")
        return data

    try:
        cfg = OmegaConf.to_container(OmegaConf.load(path / "config.yaml"), resolve=False)
        if not isinstance(cfg, dict):
            raise ValueError("not a mapping")
        scenario, seed = str(cfg["scenario"]["name"]).upper(), int(cfg.get("seed", 0))
    except Exception as err:  # YAML errors, missing keys, ...
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(f"{path / 'config.yaml'}: unreadable ({msg})") from err
    summary = load_json(path / "eval" / "summary.json")
    for key in ("capture_rate", "escape_rate"):
        v = summary.get(key)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            raise ValueError(f"{path / 'eval' / 'summary.json'}: {key}={v!r} is not a number")
    train_file = path / "metrics" / "train_summary.json"
    return Run(path=path, label=label_of(cfg), scenario=scenario, seed=seed, cfg=cfg,
               summary=summary, train=load_json(train_file) if train_file.exists() else {})


def find_runs(root: str | Path, problems: list[str] | None = None) -> list[Run]:
    """Every finished run folder under ``root`` (``config.yaml`` + ``eval/summary.json``).

    A folder that cannot be read is skipped with a warning naming the file, an unfinished
    one (``config.yaml`` but no ``eval/summary.json``, or only the partial one the test
    games write before the scripted opponents and the panel) is listed; both go to
    ``problems``.
    """
    import warnings

    problems = [] if problems is None else problems
    runs = []
    for cfg_file in sorted(Path(root).rglob("config.yaml")):
        path = cfg_file.parent
        if ".hydra" in path.parts or not (path / "metrics").exists() and \
                not (path / "eval").exists():
            continue  # Hydra's own copy, or not a run folder of rcmac-train
        if ".aborted-" in path.name or ".stale-" in path.name:
            continue  # set aside by rcmac-campaign (killed before a checkpoint; stale)
        if not (path / "eval" / "summary.json").exists():
            problems.append(f"{path}: unfinished (no eval/summary.json): not included; "
                            f"finish it with rcmac-train resume={path}")
            continue
        try:
            run = _read_run(path)
        except ValueError as err:
            problems.append(f"{err}: run skipped")
            continue
        if "training_wall_time_s" not in run.summary:  # the test games' first write only
            problems.append(f"{path}: unfinished (eval/summary.json is the test games' "
                            "partial one: the run stopped before its scripted opponents and "
                            f"panel): not included; finish it with rcmac-train resume={path}")
            continue
        runs.append(run)
    for p in problems:
        warnings.warn(p, stacklevel=2)
    return _separate_experiments(runs, problems)


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, f"{key}."))
        else:
            out[key] = json.dumps(v, sort_keys=True)
    return out


def experiment_of(cfg: dict, keep_null: bool = False) -> dict:
    """The run's config without its seed and the keys that do not change the experiment.
    A key set to null is left out with them (unless ``keep_null``): an option added to the
    project later is absent from older runs' configs and null (off) in newer ones, the same
    experiment."""
    return {k: v for k, v in _flat(cfg).items() if (keep_null or v != "null")
            and not any(k == n or k.startswith(n + ".") for n in NOT_THE_EXPERIMENT)}


def _separate_experiments(runs: list[Run], problems: list[str]) -> list[Run]:
    """Runs of one algorithm and scenario whose configs differ beyond the seed are never
    pooled: each such group's label names the keys where it differs. A second run with the
    same config and seed is not counted twice (it is listed in ``problems``)."""
    import warnings

    cells: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for r in runs:
        cells[(r.label, r.scenario)].append(r)
    kept = []
    for rs in cells.values():
        exps = [experiment_of(r.cfg) for r in rs]
        keys = sorted({k for e in exps for k in e if any(e.get(k) != x.get(k) for x in exps)})
        seen: dict[tuple, Run] = {}
        for r, e in zip(rs, exps, strict=True):
            if keys:
                r.label = f"{r.label} [" + ", ".join(
                    f"{k}={json.loads(e[k]) if k in e else None}" for k in keys) + "]"
            ident = (r.label, r.seed)
            if ident in seen:
                msg = (f"{r.path}: the same config and seed {r.seed} as {seen[ident].path}: "
                       "not counted twice")
                problems.append(msg)
                warnings.warn(msg, stacklevel=3)
                continue
            seen[ident] = r
            kept.append(r)
    return kept


def differing_settings(runs: list[Run]) -> list[str]:
    """Within each scenario, the settings outside ``algo.`` in which the algorithms' runs
    differ (a comparison should differ in the algorithm alone): one line per scenario."""
    lines = []
    for s in sorted({r.scenario for r in runs}):
        exps = {}
        for r in _by(runs, scenario=s):
            e = {k: v for k, v in experiment_of(r.cfg).items() if not k.startswith("algo.")}
            exps.setdefault(r.label.split(" [")[0], e)
        if len(exps) < 2:
            continue
        keys = sorted({k for e in exps.values() for k in e
                       if len({json.dumps(x.get(k)) for x in exps.values()}) > 1})
        if keys:
            lines.append(f"scenario {s}: the algorithms' runs differ in {', '.join(keys)} "
                         "(beyond the algorithm): their numbers are not an equal comparison")
    return lines


def _label_order(labels) -> list[str]:
    known = [lab for lab in ORDER if lab in labels]
    return known + sorted(set(labels) - set(known))


# ------------------------------------------------------------------------- numbers
RATE, COUNT, ANY = (0.0, 1.0), (0.0, math.inf), None  # each quantity's range


def _late_training_capture(r: Run, last: int = 50) -> float | None:
    """Capture rate of the run's last ``last`` training episodes (None without episodes)."""
    d = r.episodes()
    if not d:
        return None
    return float((d["outcome"][-last:] == int(Outcome.CAPTURED)).mean())


def frames_to_training_capture(r: Run, rate: float = 0.8, window: int = 200) -> float | None:
    """Frames at the first training episode where the capture rate of the last ``window``
    episodes reached ``rate`` (None: never)."""
    d = r.episodes()
    if not d or len(d["outcome"]) < window or "frames" not in d:
        return None
    captured = (d["outcome"] == int(Outcome.CAPTURED)).astype(float)
    rolling = np.convolve(captured, np.ones(window) / window, mode="valid")
    hit = np.flatnonzero(rolling >= rate - 1e-12)
    return float(d["frames"][hit[0] + window - 1]) if len(hit) else None


def training_panel(r: Run) -> list[dict]:
    """``metrics/panel.jsonl``: the fixed-opponent panel during training, one row each."""
    f = r.path / "metrics" / "panel.jsonl"
    if not f.exists():
        return []
    rows = []
    for line in f.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue  # (a line cut by a kill)
    return rows


#: the scripted evaders the scripted hunters catch (docs/baselines.md): the panel's cells
#: that time to 80% is read from
CATCHABLE = ("hunters_vs_straight@0", "hunters_vs_potential@0")


def to_panel_capture(r: Run, rate: float = 0.8, key: str = "frames") -> float | None:
    """``frames`` (or ``elapsed_s``) at the first panel during training where the hunters
    caught the straight and the potential-field evader in ``rate`` of the games on average."""
    for row in training_panel(r):
        vals = [row.get(c, {}).get("capture_rate") for c in CATCHABLE]
        if all(v is not None for v in vals) and np.mean(vals) >= rate:
            return float(row[key])
    return None


METRICS = {  # name -> (how to read it from a run, format, range)
    "capture_rate": (lambda r: r.summary.get("capture_rate"), "{:.1%}", RATE),
    "escape_rate": (lambda r: r.summary.get("escape_rate"), "{:.1%}", RATE),
    "collision_rate": (lambda r: r.summary.get("collision_rate"), "{:.1%}", RATE),
    "timeout_rate": (lambda r: r.summary.get("timeout_rate"), "{:.1%}", RATE),
    "late_training_capture": (_late_training_capture, "{:.1%}", RATE),
    "steps_to_capture": (lambda r: r.summary.get("mean_steps_to_capture"), "{:.0f}", COUNT),
    "first_capture_episode": (lambda r: r.summary.get("first_capture_episode_training"),
                              "{:.0f}", COUNT),
    "training_episodes": (lambda r: r.summary.get("training_episodes"), "{:.0f}", COUNT),
    "frames": (lambda r: r.train.get("frames"), "{:.3g}", COUNT),
    "frames_to_80_training": (frames_to_training_capture, "{:.3g}", COUNT),
    "frames_to_80_panel": (to_panel_capture, "{:.3g}", COUNT),
    "minutes_to_80_panel": (lambda r: None if (s := to_panel_capture(r, key="elapsed_s")) is None
                            else s / 60, "{:.1f}", COUNT),
    "updates": (lambda r: r.train.get("updates"), "{:.3g}", COUNT),
    "hunters_reward_per_step": (lambda r: r.summary.get("hunters_reward_per_step"), "{:.2f}",
                                ANY),
    "evader_reward_per_step": (lambda r: r.summary.get("evader_reward_per_step"), "{:.2f}",
                               ANY),
}
SCRIPTED = ["hunters_vs_straight", "hunters_vs_potential", "hunters_vs_evasive",
            "evader_vs_intercept", "evader_vs_pursuit"]


def aggregate(runs: list[Run]) -> dict[tuple[str, str], dict[str, MeanCI]]:
    """``{(label, scenario): {metric: MeanCI across seeds}}``."""
    cells: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for r in runs:
        cells[(r.label, r.scenario)].append(r)
    out = {}
    for key, rs in cells.items():
        row = {m: mean_ci((read(r) for r in rs), bounds=rng)
               for m, (read, _, rng) in METRICS.items()}
        for s in SCRIPTED:
            row[f"{s}_capture_rate"] = mean_ci(
                (r.summary.get("vs_scripted", {}).get(s, {}).get("capture_rate") for r in rs),
                bounds=RATE)
        row["seeds"] = sorted(r.seed for r in rs)
        out[key] = row
    return out


# ------------------------------------------------------------------------- figures
def _episode_curves(runs: list[Run], quantity, window: int) -> tuple[np.ndarray, list]:
    """Each run's smoothed per-episode ``quantity(episodes)``, cut to the shortest run."""
    curves = [quantity(d) for d in (r.episodes() for r in runs) if d]
    curves = [smooth(c, window) for c in curves if len(c)]
    if not curves:
        return np.array([]), []
    n = min(len(c) for c in curves)
    return np.arange(1, n + 1), [c[:n] for c in curves]


def _draw_band(ax, x, curves, label, colour, bounds=None):
    if not curves or len(x) == 0:
        return
    mean, lo, hi = band(curves, bounds=bounds)
    ax.plot(x, mean, color=colour, label=f"{label} ({len(curves)} seeds)")
    ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)


def _by(runs, label=None, scenario=None):
    return [r for r in runs if (label is None or r.label == label)
            and (scenario is None or r.scenario == scenario)]


def plot_fig11(runs: list[Run], path: Path, scenario: str = "C", window: int = 50) -> Path | None:
    """Team (hunters') reward per episode, reward per step and steps, over training."""
    sel = _by(runs, scenario=scenario)
    if not sel:
        return None
    fig = Figure(figsize=(15, 4.2))
    axes = fig.subplots(1, 3)
    panels = [
        ("hunters' total reward per episode", lambda d: d["hunters_reward"]),
        ("hunters' reward per step", lambda d: d["hunters_reward"] / np.maximum(d["steps"], 1)),
        ("steps per episode", lambda d: d["steps"]),
    ]
    for ax, (title, q) in zip(axes, panels, strict=True):
        for lab in _label_order({r.label for r in sel}):
            x, curves = _episode_curves(_by(sel, label=lab), q, window)
            _draw_band(ax, x, curves, lab, COLOURS.get(lab, "0.4"))
        ax.set(title=title, xlabel="training episode")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 11: RCMAC vs MADDPG (and MASAC) in scenario {scenario} "
                 f"(mean of {window} episodes, 95% CI across seeds)")
    return _save(fig, path)


def plot_fig12(runs: list[Run], path: Path, window: int = 50) -> Path | None:
    """Capture rate over training (mean of ``window`` episodes) in A, B and C."""
    scen = [s for s in SCENARIOS if _by(runs, scenario=s)]
    if not scen:
        return None
    fig = Figure(figsize=(5 * len(scen), 4.2))
    axes = fig.subplots(1, len(scen), squeeze=False)
    captured = lambda d: (d["outcome"] == int(Outcome.CAPTURED)).astype(float)  # noqa: E731
    for ax, s in zip(axes[0], scen, strict=True):
        sel = _by(runs, scenario=s)
        for lab in _label_order({r.label for r in sel}):
            x, curves = _episode_curves(_by(sel, label=lab), captured, window)
            _draw_band(ax, x, curves, lab, COLOURS.get(lab, "0.4"), bounds=RATE)
        ax.set(title=f"scenario {s}", xlabel="training episode", ylabel="capture rate",
               ylim=(-0.02, 1.02))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(f"Fig. 12: capture rate over training (mean of {window} episodes, "
                 "95% CI across seeds)")
    return _save(fig, path)


def _log_curves(runs: list[Run], key: str, points: int = 100):
    logs = [r.log() for r in runs]
    logs = [lg for lg in logs if key in lg and "frames" in lg and np.isfinite(lg[key]).any()]
    if not logs:
        return np.array([]), []
    end = min(np.nanmax(lg["frames"]) for lg in logs)
    x = np.linspace(0, end, points)
    curves = []
    for lg in logs:
        ok = np.isfinite(lg[key])
        curves.append(np.interp(x, lg["frames"][ok], lg[key][ok]))
    return x, curves


def plot_fig13(runs: list[Run], path: Path, group: str = "hunters") -> Path | None:
    """The group's model of its opponents' mean action beside their actual mean, and the
    model's mean-square error, over training (RCMAC's rho, MADDPG's inferred policies)."""
    key_model, key_actual = f"{group}/competitor_opponent_mean", f"{group}/opponent_action_mean"
    key_mse = f"{group}/competitor_opponent_mse"
    scen = [s for s in SCENARIOS if any(key_model in r.log() for r in _by(runs, scenario=s))]
    if not scen:
        return None
    fig = Figure(figsize=(5 * len(scen), 7.5))
    axes = fig.subplots(2, len(scen), squeeze=False)
    for j, s in enumerate(scen):
        sel = _by(runs, scenario=s)
        for lab in _label_order({r.label for r in sel}):
            rs = _by(sel, label=lab)
            c = COLOURS.get(lab, "0.4")
            x, model = _log_curves(rs, key_model)
            if not model:
                continue
            _draw_band(axes[0, j], x, model, f"{lab}: model", c)
            x, actual = _log_curves(rs, key_actual)
            if actual:
                axes[0, j].plot(x, band(actual)[0], color=c, ls="--", label=f"{lab}: actual")
            x, mse = _log_curves(rs, key_mse)
            _draw_band(axes[1, j], x, mse, lab, c)
        axes[0, j].set(title=f"scenario {s}: opponent's mean action", xlabel="frames")
        axes[1, j].set(title=f"scenario {s}: model's MSE vs actual", xlabel="frames",
                       yscale="log")
        for ax in axes[:, j]:
            ax.legend(fontsize=7)
    fig.suptitle(f"Fig. 13: the {group}' competitor model of the opponent over training")
    return _save(fig, path)


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


# ---------------------------------------------------------------------- tournaments
#: the per-run scores of a tournament (rcmac.tournament) the report aggregates; each is a
#: rate a team wants high: (name, how to read it from a run's scores)
TOURNAMENT_SCORES = {
    "hunters vs scripted evaders": lambda s: s.get("hunters_vs_scripted"),
    "hunters vs other algorithms' evaders": lambda s: s.get("hunters_vs_other_algorithms"),
    "evader uncaught by scripted hunters": lambda s: _one_minus(s.get("evader_caught_by_scripted")),
    "evader uncaught by other algorithms' hunters":
        lambda s: _one_minus(s.get("evader_caught_by_other_algorithms")),
}


def _one_minus(x):
    return None if x is None else 1.0 - x


def read_tournaments(root: Path) -> dict[str, dict[str, dict]]:
    """``{budget: {scenario: tournament.json}}`` under ``root`` (rcmac-campaign writes them
    to ``<scenario>/tournament/<budget>/``)."""
    out: dict[str, dict[str, dict]] = defaultdict(dict)
    for f in sorted(Path(root).rglob("tournament/*/tournament.json")):
        try:
            t = json.loads(f.read_text())
            out[t["budget"]][str(t["scenario"]).upper()] = {**t, "path": f}
        except (OSError, ValueError, KeyError) as err:
            import warnings

            warnings.warn(f"{f}: unreadable ({err}): left out of the report", stacklevel=2)
    return dict(out)


def tournament_scores(tournaments: dict[str, dict]) -> dict[str, dict[str, dict[str, list]]]:
    """``{score: {algorithm: {scenario: [one value per seed]}}}`` of one budget."""
    out: dict = {name: defaultdict(lambda: defaultdict(list)) for name in TOURNAMENT_SCORES}
    for scen, t in tournaments.items():
        for label in sorted(t["run_scores"]):
            sc = t["run_scores"][label]
            for name, read in TOURNAMENT_SCORES.items():
                v = read(sc)
                if v is not None:
                    out[name][sc["algorithm"]][scen].append(float(v))
    return out


def common_opponent_scores(tournament: dict, a: str, b: str,
                           side: str = "hunters") -> tuple[dict, list[str]]:
    """The hunters of each run of algorithms ``a`` and ``b`` scored against the same evaders:
    the learned evaders of every other algorithm (each run's mean capture rate over them),
    so that neither meets its own evaders, nor only the other's; all learned evaders where
    no third algorithm played. ``({a: [per seed], b: [...]}, the evaders' algorithms)``.
    ``side="evader"``: the evaders of ``a`` and ``b`` the same way, against the same
    hunters, each run's mean rate of not being caught.

    A run's "other algorithms' evaders" differ between algorithms (RCMAC's hunters meet
    MADDPG's evaders and MADDPG's do not), which tilts a comparison of two of them towards
    the one whose own evaders are the hardest to catch."""
    cp = tournament["crossplay"]
    m = np.asarray(cp["capture_rate"])
    if side == "evader":  # evaders as rows, hunters as columns, the evader's win
        m, players, opponents = 1.0 - m.T, cp["evaders"], cp["hunters"]
    else:
        players, opponents = cp["hunters"], cp["evaders"]
    of = {lab: sc["algorithm"] for lab, sc in tournament["run_scores"].items()}  # learned runs
    algo = [of.get(lab) for lab in opponents]
    third = [j for j, x in enumerate(algo) if x is not None and x not in (a, b)]
    cols = third or [j for j, x in enumerate(algo) if x is not None]
    out = {a: [], b: []}
    for i, lab in enumerate(players):
        if of.get(lab) in out and cols:
            out[of[lab]].append(float(m[i, cols].mean()))
    return out, sorted({algo[j] for j in cols})


#: the tournament scores against other algorithms' players, whose probability of
#: improvement compares both algorithms on the same opponents (:func:`common_opponent_scores`)
COMMON_OPPONENTS = {"hunters vs other algorithms' evaders": "hunters",
                    "evader uncaught by other algorithms' hunters": "evader"}


def aggregate_tournaments(tournaments: dict[str, dict], reference: str = "rcmac") -> dict:
    """Per score and algorithm the IQM over every run of every scenario with its stratified
    bootstrap interval, and the probability that ``reference`` improves on each other
    algorithm (docs/results.md#statistics)."""
    from rcmac.evaluation.stats import iqm_ci, probability_of_improvement

    scores = tournament_scores(tournaments)
    scen = sorted(tournaments)
    out: dict = {}
    for name, by_algo in scores.items():
        algos = list(by_algo)
        row = {a: iqm_ci([by_algo[a].get(s, []) for s in scen]) for a in algos}
        poi = {}
        if reference in by_algo:
            for a in algos:
                if a == reference:
                    continue
                x = [by_algo[reference].get(s, []) for s in scen]
                y = [by_algo[a].get(s, []) for s in scen]
                if name in COMMON_OPPONENTS:  # both against the same opponents
                    common = [common_opponent_scores(tournaments[s], reference, a,
                                                     COMMON_OPPONENTS[name])[0] for s in scen]
                    x, y = [c[reference] for c in common], [c[a] for c in common]
                poi[a] = probability_of_improvement(x, y)
        out[name] = {"iqm": row, "probability_of_improvement": poi,
                     "per_seed": {a: dict(v) for a, v in by_algo.items()}}
    return out


def _tournament_markdown(root: Path, tournaments: dict[str, dict[str, dict]]) -> list[str]:
    if not tournaments:
        return []
    md = ["## Tournament: every algorithm's hunters against every algorithm's evader", "",
          "Each cell: the capture rate of one hunter algorithm against one evader algorithm, "
          "the mean over all pairs of their seeds (the scripted players are one 'seed' each), "
          "and in brackets the value of that block as a zero-sum matrix game (the hunters "
          "choosing among their seeds, the evader among its own). Rows want it high, "
          "columns low; the diagonal is self-play. `final`: each run's final.pt, after the "
          "same number of frames; `walltime`: each run's snapshot at the wall time of the "
          "scenario's fastest run.", ""]
    for budget in ("final", "walltime", *sorted(set(tournaments) - {"final", "walltime"})):
        for scen in sorted(tournaments.get(budget, {})):
            t = tournaments[budget][scen]
            games = t["crossplay"]["games_per_cell"]
            head = f"### {scen}, {budget}"
            if t.get("wall_time_s") is not None:
                head += f" ({t['wall_time_s'] / 60:.1f} min of training)"
            md += [head, "", f"{games} games per pair of runs.", "",
                   "| hunters \\ evader | " + " | ".join(t["evader_algorithms"]) + " |",
                   "|---|" + "---|" * len(t["evader_algorithms"])]
            for i, h in enumerate(t["hunter_algorithms"]):
                cells = [f"{m:.1%} ({v:.1%})" for m, v in zip(
                    t["algorithm_capture_rate"][i], t["algorithm_game_value"][i], strict=True)]
                md.append(f"| {h} | " + " | ".join(cells) + " |")
            png = Path(t["path"]).parent / "algorithms.png"
            rel = png.relative_to(root) if png.is_relative_to(root) else png
            md += ["", f"![{scen} {budget}](../{rel})", ""]
            if t.get("left_out"):
                md += [f"Left out (no policy snapshot that early in the run's folder): {', '.join(t['left_out'])}.", ""]
    for budget in ("final", "walltime"):
        if budget not in tournaments:
            continue
        agg = aggregate_tournaments(tournaments[budget])
        md += [f"### Every scenario together ({budget})", "",
               "Interquartile mean over all runs of all scenarios (each run one seed in one "
               "scenario) with its 95% stratified-bootstrap interval (runs resampled within "
               "their scenario; 2,000 resamples; rliable's method); then the probability that "
               "a run of RCMAC scores above a run of the other algorithm in the same scenario "
               "(ties half), averaged over scenarios, with its interval; in the rows against "
               "other algorithms' players both are scored there against the same opponents, "
               "the third algorithms' (all learned ones where two played), so that neither "
               "meets its own team nor only the other's. Per seed: each scenario's values in "
               "seed order.", "",
               "| score | algorithm | IQM [95% CI] | per seed | P(RCMAC > it) [95% CI] |",
               "|---|---|---|---|---|"]
        for name, a in agg.items():
            for algo, v in a["iqm"].items():
                seeds = "; ".join(f"{s}: " + ", ".join(f"{x:.0%}" for x in xs)
                                  for s, xs in sorted(a["per_seed"][algo].items()))
                poi = a["probability_of_improvement"].get(algo)
                md.append(f"| {name} | {algo} | {v.format()} | {seeds} | "
                          f"{poi.format('{:.2f}') if poi is not None else ''} |")
        md.append("")
    return md


PANEL_CELLS = ("hunters_vs_straight@0", "hunters_vs_potential@0", "hunters_vs_evasive@0",
               "evader_vs_intercept@0", "evader_vs_pursuit@0")


def panel_at(r: Run, seconds: float) -> dict | None:
    """The run's last panel during training taken at most ``seconds`` into training."""
    rows = [row for row in training_panel(r) if row.get("elapsed_s", math.inf) <= seconds]
    return rows[-1] if rows else None


def _walltime_markdown(runs: list[Run]) -> list[str]:
    """The same-wall-time table: every run's panel during training at the training time of
    its scenario's fastest run (docs/results.md#budgets)."""
    md = []
    for s in SCENARIOS:
        sel = [r for r in _by(runs, scenario=s) if r.summary.get("training_wall_time_s")]
        if len({r.label for r in sel}) < 2 or not any(training_panel(r) for r in sel):
            continue
        t = min(float(r.summary["training_wall_time_s"]) for r in sel)
        if not md:
            md += ["## The same wall time: the panel during training", "",
                   "Each run's fixed-opponent panel during training (every "
                   "`train.panel_every_min`, `train.panel_episodes` games per cell, at the "
                   "fixed start), the last one taken no later than the training time of the "
                   "scenario's fastest run: every algorithm after the same minutes of "
                   "training. Capture rates, mean over seeds [95% t interval] and each seed; "
                   "hunters want them high, the evader low.", ""]
        md += [f"### {s}: after {t / 60:.1f} min of training", "",
               "| algorithm | frames then | " + " | ".join(c.replace("_", " ") for c in
                                                        PANEL_CELLS) + " |",
               "|---|---|" + "---|" * len(PANEL_CELLS)]
        for lab in _label_order({r.label for r in sel}):
            rs = sorted(_by(sel, label=lab), key=lambda r: r.seed)
            rows = [panel_at(r, t) for r in rs]
            frames = [row["frames"] for row in rows if row]
            cells = []
            for c in PANEL_CELLS:
                vals = [row.get(c, {}).get("capture_rate") if row else None for row in rows]
                ci = mean_ci(vals, bounds=RATE)
                cells.append(ci.format("{:.0%}") + " (" + ", ".join(
                    "-" if v is None else f"{v:.0%}" for v in vals) + ")")
            md.append(f"| {lab} | {', '.join(f'{f:.3g}' for f in frames) or '-'} | "
                      + " | ".join(cells) + " |")
        md.append("")
    return md


# --------------------------------------------------------------------- paper's claims
#: the paper's first capture in training (episode), per scenario (Section 5)
PAPER_FIRST_CAPTURE = {"A": 60, "B": 21, "C": 3}


def model_error(r: Run, group: str = "hunters") -> tuple[float, float] | None:
    """The group's model of its opponents' actions (RCMAC's rho, MADDPG's inferred
    policies): its logged MSE early (median of the first tenth of training's rows) and at
    the end (median of the last quarter); None without the log."""
    lg = r.log()
    key = f"{group}/competitor_opponent_mse"
    if key not in lg or "frames" not in lg:
        return None
    mse = lg[key][np.isfinite(lg[key])]
    if len(mse) < 8:
        return None
    return (float(np.median(mse[:max(2, len(mse) // 10)])),
            float(np.median(mse[-max(2, len(mse) // 4):])))


def frames_to_model_convergence(r: Run, group: str = "hunters") -> float | None:
    """Frames from which on the group's model of its opponents' actions stayed within twice
    its final error (:func:`model_error`); None without the log, and None where the error
    never fell to half its early value: a model whose error grows as its opponent learns
    has not converged at any time."""
    lg = r.log()
    key = f"{group}/competitor_opponent_mse"
    err = model_error(r, group)
    if err is None or not err[1] <= 0.5 * err[0]:
        return None
    ok = np.isfinite(lg[key])
    mse, frames = lg[key][ok], lg["frames"][ok]
    final = err[1]
    above = np.flatnonzero(mse > 2 * final)  # settled: within twice it from then on
    i = 0 if len(above) == 0 else int(above[-1]) + 1
    return float(frames[i]) if i < len(frames) else None


def _verdict(p) -> str:
    """From a probability of improvement with its interval: reproduced (the interval above
    1/2), contradicted (below), undecided (it holds 1/2, or too few runs)."""
    if not math.isfinite(p.value) or not math.isfinite(p.low):
        return "undecided (too few runs)"
    if p.low > 0.5:
        return "**reproduced**"
    if p.high < 0.5:
        return "**not reproduced** (the other way round)"
    return "undecided"


def paper_claims(runs: list[Run], tournaments: dict[str, dict[str, dict]],
                 reference: str = "rcmac", baseline: str = "maddpg") -> list[tuple[str, str, str]]:
    """Each of the paper's claims beside what these runs measured: ``(claim, measured,
    verdict)``. A comparison is decided by the probability of improvement of ``reference``
    over ``baseline`` (stratified bootstrap, 95%): reproduced when its interval lies above
    1/2, not reproduced when below."""
    from rcmac.evaluation.stats import iqm, probability_of_improvement

    out = []
    scen = [s for s in SCENARIOS if _by(runs, scenario=s)]

    def per_seed(label, s, read):
        return [v for v in (read(r) for r in _by(runs, label=label, scenario=s))
                if v is not None and math.isfinite(float(v))]

    def seeds_text(vals, fmt):
        return ", ".join(fmt.format(v) for v in vals) if vals else "none"

    # first capture in training
    for s in scen:
        read = METRICS["first_capture_episode"][0]
        vals = per_seed(reference, s, read)
        n = len(_by(runs, label=reference, scenario=s))
        paper = PAPER_FIRST_CAPTURE[s]
        if len(vals) < 2:
            verdict = "undecided (too few runs)" if vals else "**not reproduced** (no capture)"
        else:
            verdict = ("**reproduced**" if min(vals) <= paper <= max(vals) else
                       f"**not reproduced** ({'earlier' if max(vals) < paper else 'later'})")
        out.append((f"{s}: RCMAC's first capture in training at episode {paper}",
                    f"episodes {seeds_text(vals, '{:.0f}')} ({len(vals)} of {n} seeds)",
                    verdict))
    # RCMAC above MADDPG: the tournament's hunters, both against the same evaders (those of
    # the other algorithms, common_opponent_scores)
    t = tournaments.get("final", {})
    for s in scen:
        x = y = []
        if s in t and "crossplay" in t[s]:
            common, against = common_opponent_scores(t[s], reference, baseline)
            x, y = common[reference], common[baseline]
        if not x or not y:
            source = "test captures against the co-trained evader"
            x = per_seed(reference, s, METRICS["capture_rate"][0])
            y = per_seed(baseline, s, METRICS["capture_rate"][0])
        else:
            source = (f"tournament: both algorithms' hunters against the evaders of "
                      f"{', '.join(against)}")
        p = probability_of_improvement([x], [y])
        out.append((f"{s}: RCMAC's hunters capture more than MADDPG's",
                    f"{source}: RCMAC {seeds_text(x, '{:.1%}')} (IQM {iqm(x):.1%}) vs MADDPG "
                    f"{seeds_text(y, '{:.1%}')} (IQM {iqm(y):.1%}); P(RCMAC > MADDPG) "
                    f"{p.format('{:.2f}')}" if x and y else "no runs to compare",
                    _verdict(p) if x and y else "undecided (no runs)"))
    # fewer steps to capture in C
    if "C" in scen:
        read = METRICS["steps_to_capture"][0]
        x, y = per_seed(reference, "C", read), per_seed(baseline, "C", read)
        p = probability_of_improvement([[-v for v in x]], [[-v for v in y]])
        out.append(("C: RCMAC captures in fewer steps than MADDPG",
                    f"mean steps to capture in the test: RCMAC {seeds_text(x, '{:.0f}')} vs "
                    f"MADDPG {seeds_text(y, '{:.0f}')}; P(RCMAC fewer) {p.format('{:.2f}')}",
                    _verdict(p) if x and y else "undecided (no captures)"))
    # the competitor model converges earlier
    x = [per_seed(reference, s, frames_to_model_convergence) for s in scen]
    y = [per_seed(baseline, s, frames_to_model_convergence) for s in scen]
    parts = []
    for s in scen:
        for name, label in (("RCMAC", reference), ("MADDPG", baseline)):
            errs = [e for e in (model_error(r) for r in _by(runs, label=label, scenario=s)) if e]
            parts.append(f"{s} {name} " + (", ".join(f"{a:.3g} -> {b:.3g}" for a, b in errs)
                                            if errs else "not logged"))
    errors = "; ".join(parts)
    if any(x) and any(y):
        p = probability_of_improvement([[-v for v in a] for a in x], [[-v for v in b] for b in y])
        measured = ("frames from which on the hunters' model of the evader's action stayed "
                    "within twice its final error: " + "; ".join(
                        f"{s} RCMAC {seeds_text(a, '{:.3g}')} vs MADDPG {seeds_text(b, '{:.3g}')}"
                        for s, a, b in zip(scen, x, y, strict=True)) +
                    f"; P(RCMAC earlier) {p.format('{:.2f}')}")
        verdict = _verdict(p)
    else:
        measured = "no convergence to time"
        verdict = "undecided (a model that did not converge in its runs)"
    out.append(("RCMAC's competitor model converges earlier than MADDPG's inferred policies",
                f"{measured}; the hunters' model error (MSE of the evader's action), early -> "
                f"end of training, per seed: {errors} (converged: the error fell to half its "
                "early value or less)", verdict))
    # more hunters capture earlier
    read = METRICS["first_capture_episode"][0]
    med = {s: np.median(v) for s in scen if (v := per_seed(reference, s, read))}
    if len(med) >= 2:
        order = sorted(med, key=med.get)
        claimed = [s for s in ("C", "B", "A") if s in med]
        verdict = "**reproduced**" if order == claimed else "**not reproduced**"
    else:
        verdict = "undecided (first captures in fewer than two scenarios)"
    out.append(("more hunters capture earlier (first capture C before B before A)",
                "median first-capture episode of RCMAC: " + ", ".join(
                    f"{s} {v:.0f}" for s, v in med.items()) if med else "no captures",
                verdict))
    return out


# ------------------------------------------------------------------------ markdown
def _budget(runs: list[Run]) -> list[str]:
    lines = []
    seen = set()
    for r in runs:
        t, a = r.cfg.get("train", {}), r.cfg.get("algo", {})
        key = (t.get("max_minutes"), t.get("max_frames"), t.get("episodes"),
               r.cfg.get("env", {}).get("num_envs"), tuple(a.get("hunters", {}).get(
                   "num_cells", [])), t.get("num_threads"), r.cfg.get("eval", {}).get("episodes"))
        if key in seen:
            continue
        seen.add(key)
        minutes, frames, episodes, envs, cells, threads, test = key
        stop = [f"{minutes} min of wall time" if minutes is not None else None,
                f"{frames} frames" if frames is not None else None,
                f"{episodes} episodes"]
        lines.append(f"- training stops at the first of: {', '.join(s for s in stop if s)}; "
                     f"{envs} games in parallel, networks {list(cells)}, "
                     f"{threads or 'default'} torch thread(s) per run; {test} test episodes")
    return lines


def write_report(root: str | Path, out: str | Path | None = None,
                 command: str | None = None) -> Path:
    """Write ``report.md``, ``report.json`` and the figures; return the report's path."""
    root = Path(root)
    problems: list[str] = []
    runs = find_runs(root, problems)
    if not runs:
        raise FileNotFoundError(f"{root}: no finished runs (folders with config.yaml and "
                                "eval/summary.json) under it")
    out = Path(out) if out is not None else root / "report"
    out.mkdir(parents=True, exist_ok=True)
    cells = aggregate(runs)
    figs = {
        "fig11": plot_fig11(runs, out / "fig11_rcmac_vs_maddpg_C.png"),
        "fig12": plot_fig12(runs, out / "fig12_capture_rate.png"),
        "fig13": plot_fig13(runs, out / "fig13_competitor_model.png"),
    }
    labels = _label_order({r.label for r in runs})
    md = [f"# Results: {len(runs)} runs under `{root}`", ""]
    if command:
        md += ["Made by:", "", "```", command, "```", ""]
    md += ["## Budget", "", *_budget(runs), "",
           "Every number is the mean over seeds with its 95% confidence interval (Student's t, "
           "scipy.stats) in brackets, cut to the quantity's range (rates to [0, 1]); test "
           "episodes are played against the learned opponent of the same run.", ""]
    cols = ["capture_rate", "escape_rate", "steps_to_capture", "late_training_capture",
            "first_capture_episode", "training_episodes", "frames", "updates"]
    md += ["## Test episodes against the learned opponent", "",
           "| scenario | algorithm | seeds | " + " | ".join(c.replace("_", " ") for c in cols)
           + " |", "|" + "---|" * (len(cols) + 3)]
    for s in SCENARIOS + tuple(sorted({r.scenario for r in runs} - set(SCENARIOS))):
        for lab in labels:
            row = cells.get((lab, s))
            if row is None:
                continue
            vals = [row[c].format(METRICS[c][1]) for c in cols]
            md.append(f"| {s} | {lab} | {len(row['seeds'])} | " + " | ".join(vals) + " |")
    md += ["", "Steps to capture: over the captured test episodes; late training capture: the "
           "capture rate of the last 50 training episodes (played while both groups were "
           "still learning, unlike the test); first capture episode: the training episode "
           "of the first capture, over the seeds that had one.", ""]
    md += ["## Time to 80%", "",
           "Frames until the capture rate of the last 200 training episodes first reached 80% "
           "(the training games: against the co-trained evader and whatever else the recipe "
           "plays), and frames and minutes until the fixed-opponent panel during training "
           "first saw the hunters catch the straight-to-target and the potential-field "
           "evaders in 80% of its games on average; over the seeds that got there.", "",
           "| scenario | algorithm | seeds | frames to 80% (training) | frames to 80% (panel) "
           "| minutes to 80% (panel) |", "|---|---|---|---|---|---|"]
    for s in SCENARIOS:
        for lab in labels:
            row = cells.get((lab, s))
            if row is not None:
                md.append(f"| {s} | {lab} | {len(row['seeds'])} | " + " | ".join(
                    row[c].format(METRICS[c][1]) for c in (
                        "frames_to_80_training", "frames_to_80_panel", "minutes_to_80_panel"))
                    + " |")
    md.append("")
    if any(r.summary.get("vs_scripted") for r in runs):
        md += ["## Each learned team against the scripted opponents", "",
               "Capture rate (hunters want it high, the evader low).", "",
               "| scenario | algorithm | hunters vs straight evader | hunters vs potential "
               "evader | evader vs intercept hunters | evader vs pursuit hunters |",
               "|---|---|---|---|---|---|"]
        for s in SCENARIOS:
            for lab in labels:
                row = cells.get((lab, s))
                if row is None:
                    continue
                vals = [row[f"{k}_capture_rate"].format("{:.1%}") for k in SCRIPTED]
                md.append(f"| {s} | {lab} | " + " | ".join(vals) + " |")
        md.append("")
    md += ["## Figures", ""]
    for name, f in figs.items():
        if f is not None:
            md += [f"![{name}]({f.name})", ""]
    md += _walltime_markdown(runs)
    tournaments = read_tournaments(root)
    md += _tournament_markdown(root, tournaments)
    if {"rcmac", "maddpg"} <= set(labels):
        md += ["## The paper's claims", "",
               "Each claim beside what these runs measured. A comparison is decided by the "
               "probability that a run of RCMAC does better than a run of MADDPG with its 95% "
               "stratified-bootstrap interval: reproduced when the interval lies above 1/2, "
               "not reproduced when below, undecided when it holds 1/2. With 3-5 seeds a "
               "percentile bootstrap understates the uncertainty: read the per-seed values "
               "beside it.", "",
               "| the paper | measured here | verdict |", "|---|---|---|",
               *[f"| {c} | {m} | {v} |" for c, m, v in paper_claims(runs, tournaments)], ""]
    differ = differing_settings(runs)
    if differ:
        md += ["## Not an equal comparison", "", *[f"- {d}" for d in differ], ""]
        for d in differ:
            import warnings

            warnings.warn(d, stacklevel=2)
    if problems:
        md += ["## Not included", "", *[f"- {p}" for p in problems], ""]
    panel_cells = sorted({k for r in runs for k in r.test_panel()},
                         key=lambda k: (not k.startswith("hunters"), PANEL_ORDER.get(k, 9), k))
    head = "| run | algorithm | scenario | seed | capture | escape | episodes |"
    if panel_cells:  # the test panel of each run: final.pt (best.pt)
        head += "".join(f" {k.replace('_vs_', ' vs ')} |" for k in panel_cells)
        md += ["## Runs", "", "Capture rate and escape rate against the co-trained opponent; "
               "then each cell of the fixed-opponent test panel at the fixed start: final.pt "
               "(best.pt), capture rates (the hunters want them high, the evader low).", ""]
    else:
        md += ["## Runs", ""]
    md += [head, "|" + "---|" * (7 + len(panel_cells))]
    for r in sorted(runs, key=lambda r: (r.scenario, labels.index(r.label), r.seed)):
        rel = r.path.relative_to(root) if r.path.is_relative_to(root) else r.path
        final, best = r.test_panel("final"), r.test_panel("best")
        panel_text = "".join(
            f" {final[k]:.1%}" + (f" ({best[k]:.1%})" if k in best else "") + " |"
            if k in final else " |" for k in panel_cells)
        md.append(f"| `{rel}` | {r.label} | {r.scenario} | {r.seed} | "
                  f"{r.summary.get('capture_rate', math.nan):.1%} | "
                  f"{r.summary.get('escape_rate', math.nan):.1%} | "
                  f"{r.summary.get('training_episodes')} |{panel_text}")
    (out / "report.md").write_text("\n".join(md) + "\n")
    as_json = {f"{lab}|{s}": {k: (v.__dict__ if isinstance(v, MeanCI) else v)
                              for k, v in row.items()} for (lab, s), row in cells.items()}
    (out / "report.json").write_text(json.dumps(json_safe(as_json), indent=2))
    if tournaments or differ:  # the aggregates across scenarios (docs/results.md#statistics)
        agg = {b: {name: {part: {al: getattr(x, "__dict__", x) for al, x in v.items()}
                          for part, v in a.items()}
                   for name, a in aggregate_tournaments(t).items()}
               for b, t in tournaments.items()}
        (out / "aggregates.json").write_text(json.dumps(json_safe(
            {"tournament": agg, "not_an_equal_comparison": differ}), indent=2))
    return out / "report.md"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="rcmac-report", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep_dir", help="a folder of runs (e.g. a --multirun sweep folder)")
    p.add_argument("--out", help="where to write the report (default: SWEEP_DIR/report)")
    p.add_argument("--command", help="the command that made the runs, quoted in the report")
    args = p.parse_args(argv)
    import warnings

    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            path = write_report(args.sweep_dir, args.out, args.command)
        for w in seen:
            print(f"rcmac-report: {w.message}", file=sys.stderr)
    except FileNotFoundError as err:
        print(f"rcmac-report: {err}", file=sys.stderr)
        return 2
    print(f"report: {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
