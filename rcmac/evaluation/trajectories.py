"""3-D trajectory plots of hunting games (the paper's Figs. 5, 7 and 9).

:func:`record_episodes` plays a few games with a policy and returns the
rollout; :func:`extract_trajectories` turns a rollout (or a list of position
arrays) into one :class:`GameTrajectory` per game, cut where the game ended;
:func:`plot_trajectories` draws them into a PNG (a matplotlib
``Figure``, so the caller's backend is left alone):
the evader in pink, each hunter in its own colour, start points as circles,
end points as crosses (a star where the evader was captured), the escape
target T and the box's edges.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from matplotlib.figure import Figure  # not pyplot: the user's backend stays as it is
from tensordict import TensorDictBase

from rcmac.envs.params import GameParams
from rcmac.envs.rules import Outcome

EVADER_COLOUR = "#e7298a"  # pink, as the paper's evader
HUNTER_COLOURS = ("#1b9e77", "#1f78b4", "#ff7f00", "#6a3d9a", "#8c564b", "#b2a400",
                  "#17becf", "#525252")  # hunter 0 green as in the paper's Fig. 5


@dataclass
class GameTrajectory:
    """Positions of one game, cut at its end.

    Attributes:
        hunters: ``[T + 1, n_h, 3]`` positions from the start to the last step played.
        evader: ``[T + 1, 3]``.
        outcome: the game's :class:`Outcome` (``RUNNING`` if it had not ended).
    """

    hunters: np.ndarray
    evader: np.ndarray
    outcome: Outcome = Outcome.RUNNING

    @property
    def steps(self) -> int:
        return len(self.evader) - 1


@torch.no_grad()
def record_episodes(env, policy, n_games: int | None = None,
                    max_steps: int | None = None) -> TensorDictBase:
    """Play the games of ``env`` with ``policy`` until each has ended; return the rollout.

    Every game is played once from a fresh reset; a game that has ended is not
    reset and keeps being stepped until the last one ends (or ``max_steps``,
    default the env's own limit), and :func:`extract_trajectories` cuts it at
    its first end. Returns a ``[n_games, T]`` tensordict laid out like
    ``env.rollout``'s (``n_games`` defaults to, and may not exceed, ``num_envs``).
    """
    num_envs = env.batch_size[0]
    n = num_envs if n_games is None else int(n_games)
    if not 1 <= n <= num_envs:
        raise ValueError(f"record_episodes: n_games={n_games} must be in [1, num_envs={num_envs}]")
    max_steps = int(max_steps or env.game.max_steps)
    td = env.reset()
    ended = torch.zeros(num_envs, dtype=torch.bool, device=env.device)
    steps = []
    for _ in range(max_steps):
        td = env.step(policy(td))
        steps.append(td.copy())
        ended |= td.get(("next", "done")).reshape(num_envs)
        if ended[:n].all():
            break
        td = env.step_mdp(td)
    return torch.stack(steps, dim=1)[:n]


def _from_rollout(td: TensorDictBase) -> list[GameTrajectory]:
    if td.batch_dims == 1:
        td = td.unsqueeze(0)
    h0 = td.get(("hunters", "eta"))[:, :1, ..., :3]
    e0 = td.get(("evader", "eta"))[:, :1, ..., :3]
    h = torch.cat((h0, td.get(("next", "hunters", "eta"))[..., :3]), dim=1)
    e = torch.cat((e0, td.get(("next", "evader", "eta"))[..., :3]), dim=1)[..., 0, :]
    outcome = td.get(("next", "outcome"), None)
    if outcome is None:
        outcome = torch.where(td.get(("next", "done")), 4, 0)  # no code: call it a timeout
    outcome = outcome.reshape(td.shape)
    games = []
    for g in range(td.shape[0]):
        ended = (outcome[g] != int(Outcome.RUNNING)).nonzero()
        last = int(ended[0]) + 1 if len(ended) else outcome.shape[1]
        code = Outcome(int(outcome[g, last - 1]))
        games.append(GameTrajectory(h[g, : last + 1].cpu().numpy(),
                                    e[g, : last + 1].cpu().numpy(), code))
    return games


def extract_trajectories(trajs) -> list[GameTrajectory]:
    """One :class:`GameTrajectory` per game from any accepted input.

    Accepts a rollout tensordict (``[num_envs, T]`` or ``[T]``, with
    ``(group, "eta")``, ``("next", group, "eta")`` and ``("next", "outcome")``),
    a :class:`GameTrajectory` or a list of them, or a list of games each given
    as a ``(hunters [T, n_h, 3], evader [T, 3])`` pair or a ``[T, n_h + 1, 3]``
    array (hunters first, the evader last).
    """
    if isinstance(trajs, TensorDictBase):
        return _from_rollout(trajs)
    if isinstance(trajs, GameTrajectory):
        return [trajs]
    games = []
    for game in trajs:
        if isinstance(game, GameTrajectory):
            games.append(game)
        elif isinstance(game, (tuple, list)) and len(game) == 2:
            hunters = np.asarray(game[0], dtype=float)
            evader = np.asarray(game[1], dtype=float).reshape(-1, 3)
            if hunters.ndim == 2:
                hunters = hunters[:, None, :]
            games.append(GameTrajectory(hunters, evader))
        else:
            arr = np.asarray(game, dtype=float)
            if arr.ndim != 3 or arr.shape[-1] != 3 or arr.shape[1] < 2:
                raise ValueError(f"a game must be [T, n_hunters + 1, 3] positions, got shape "
                                 f"{arr.shape}")
            games.append(GameTrajectory(arr[:, :-1], arr[:, -1]))
    return games


def _draw_box(ax, box: Sequence[float]) -> None:
    bx, by, bz = box
    corners = np.array([[x, y, z] for x in (0, bx) for y in (0, by) for z in (0, bz)])
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) == 1:
                ax.plot(*corners[[i, j]].T, color="0.75", lw=0.6)
    ax.set_xlim(0, bx)
    ax.set_ylim(0, by)
    ax.set_zlim(0, bz)


def plot_trajectories(
    trajs,
    path: str | os.PathLike,
    target: Sequence[float] | None = GameParams().target,
    box: Sequence[float] = GameParams().box,
    title: str | None = None,
    *,
    max_games: int = 8,
    view: tuple[float, float] = (24.0, -115.0),
    dpi: int = 120,
) -> Path:
    """Draw the 3-D trajectories of one or several games into a PNG at ``path``.

    Args:
        trajs: a rollout tensordict or a list of games (see :func:`extract_trajectories`).
        path: the PNG file to write (folders are created).
        target: the escape target T, drawn as a black triangle (``None``: not drawn).
        box: the box's extent (m), drawn as its edges and used as the axis limits.
        title: figure title; each game's outcome and length are added per panel.
        max_games: at most this many games are drawn, one panel each.
        view: the 3-D view's (elevation, azimuth) in degrees.
        dpi: resolution.

    Returns:
        The path written.
    """
    games = extract_trajectories(trajs)[:max_games]
    if not games:
        raise ValueError("plot_trajectories: no game to draw")
    n = len(games)
    cols = min(n, 3)
    rows = (n + cols - 1) // cols
    fig = Figure(figsize=(5.2 * cols, 4.6 * rows), dpi=dpi)
    for k, game in enumerate(games):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        _draw_box(ax, box)
        ax.view_init(elev=view[0], azim=view[1])
        for i in range(game.hunters.shape[1]):
            c = HUNTER_COLOURS[i % len(HUNTER_COLOURS)]
            tr = game.hunters[:, i]
            ax.plot(*tr.T, color=c, lw=1.2, label=f"hunter {i}" if k == 0 else None)
            ax.scatter(*tr[0], color=c, marker="o", s=22)
            ax.scatter(*tr[-1], color=c, marker="x", s=30)
        ax.plot(*game.evader.T, color=EVADER_COLOUR, lw=1.8, label="evader" if k == 0 else None)
        ax.scatter(*game.evader[0], color=EVADER_COLOUR, marker="o", s=30)
        if game.outcome == Outcome.CAPTURED:  # a star where the evader was caught
            ax.scatter(*game.evader[-1], color=EVADER_COLOUR, marker="*", s=160,
                       edgecolors="k", linewidths=0.6)
        else:
            ax.scatter(*game.evader[-1], color=EVADER_COLOUR, marker="X", s=50)
        if target is not None:
            ax.scatter(*target, color="k", marker="^", s=50, label="target T" if k == 0 else None)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ended = "" if game.outcome == Outcome.RUNNING else f"{game.outcome.name.lower()} after "
        ax.set_title(f"game {k}: {ended}{game.steps} steps", fontsize=9)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 8), fontsize=8,
               frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
