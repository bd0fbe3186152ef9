"""Training curves in the style of the paper's Figure 6, from ``metrics/episodes.csv``.

(a) cumulative capture and escape rate, (b) steps per episode, (c) total reward
per episode and (d) reward per step, each group drawn apart (never averaged
across the two teams).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure  # not pyplot: the user's backend stays as it is

from rcmac.envs.groups import GROUPS
from rcmac.envs.rules import Outcome

COLOURS = {"hunters": "#1b9e77", "evader": "#e7298a"}


def read_episodes(path: str | Path) -> dict[str, np.ndarray]:
    """A metrics CSV as ``{column: array}``; empty or non-numeric cells are NaN."""
    with Path(path).open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}

    def num(v):
        try:
            return float(v)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([num(r.get(k)) for r in rows]) for k in rows[0]}


def smooth(x: np.ndarray, window: int) -> np.ndarray:
    if len(x) == 0 or window <= 1:
        return x
    w = min(window, len(x))
    c = np.cumsum(np.insert(x, 0, 0.0))
    head = c[1:w] / np.arange(1, w)
    return np.concatenate((head, (c[w:] - c[:-w]) / w))


def plot_training_curves(episodes_csv: str | Path, path: str | Path, title: str | None = None,
                         window: int = 50) -> Path:
    """Draw Figure 6 (a)-(d) into ``path`` (PNG)."""
    d = read_episodes(episodes_csv)
    fig = Figure(figsize=(11, 7.5))
    axes = fig.subplots(2, 2)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not d:
        fig.suptitle("no finished training episodes yet")
        fig.savefig(path, dpi=110)
        return path
    ep = np.arange(1, len(d["outcome"]) + 1)
    captured = (d["outcome"] == int(Outcome.CAPTURED)).astype(float)
    escaped = (d["outcome"] == int(Outcome.ESCAPED)).astype(float)
    ax = axes[0, 0]
    ax.plot(ep, np.cumsum(captured) / ep, color=COLOURS["hunters"], label="capture rate")
    ax.plot(ep, np.cumsum(escaped) / ep, color=COLOURS["evader"], label="escape rate")
    ax.set(title="(a) cumulative capture / escape rate", xlabel="episode", ylim=(0, 1))
    ax.legend()
    ax = axes[0, 1]
    ax.plot(ep, d["steps"], color="0.75", lw=0.6)
    ax.plot(ep, smooth(d["steps"], window), color="k", label=f"mean of {window}")
    ax.set(title="(b) steps per episode", xlabel="episode")
    ax.legend()
    for g in GROUPS:
        r = d[f"{g}_reward"]
        axes[1, 0].plot(ep, smooth(r, window), color=COLOURS[g], label=g)
        axes[1, 1].plot(ep, smooth(r / np.maximum(d["steps"], 1), window), color=COLOURS[g],
                        label=g)
    axes[1, 0].set(title="(c) total reward per episode", xlabel="episode")
    axes[1, 1].set(title="(d) reward per step", xlabel="episode")
    for ax in axes[1]:
        ax.axhline(0, color="0.8", lw=0.8)
        ax.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
