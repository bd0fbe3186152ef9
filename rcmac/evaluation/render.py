"""Watching test games: an animated 3-D view (GIF or MP4, written by imageio) and an
interactive 3-D viewer (one self-contained plotly HTML file, with a time slider).

``rcmac-eval ... video=true`` calls :func:`render_games` on the games the test recorded
(``trajectories.npz`` beside ``summary.json``). Needs ``pip install 'rcmac[video]'``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rcmac.envs.rules import Outcome
from rcmac.evaluation.trajectories import EVADER_COLOUR, HUNTER_COLOURS, GameTrajectory

FORMATS = ("gif", "mp4")


def save_trajectories(path: str | Path, games: Sequence[GameTrajectory], *,
                      box: Sequence[float], target: Sequence[float] | None) -> Path:
    """The recorded games in one ``.npz`` (positions per game, outcome, box, target)."""
    path = Path(path)
    arrays = {"box": np.asarray(box, dtype=np.float32),
              "target": np.asarray(target if target is not None else [np.nan] * 3,
                                   dtype=np.float32),
              "outcomes": np.asarray([int(g.outcome) for g in games], dtype=np.int64)}
    for k, g in enumerate(games):
        arrays[f"hunters_{k}"] = np.asarray(g.hunters, dtype=np.float32)
        arrays[f"evader_{k}"] = np.asarray(g.evader, dtype=np.float32)
    np.savez_compressed(path, **arrays)
    return path


def load_trajectories(path: str | Path):
    """``(games, box, target)`` from :func:`save_trajectories`."""
    with np.load(path) as d:
        games = [GameTrajectory(d[f"hunters_{k}"], d[f"evader_{k}"], Outcome(int(o)))
                 for k, o in enumerate(d["outcomes"])]
        target = None if np.isnan(d["target"]).any() else tuple(float(t) for t in d["target"])
        return games, tuple(float(b) for b in d["box"]), target


def _frames(n_steps: int, max_frames: int) -> np.ndarray:
    """The steps shown: all of them, or ``max_frames`` evenly spaced (first and last kept)."""
    if n_steps + 1 <= max_frames:
        return np.arange(n_steps + 1)
    return np.unique(np.linspace(0, n_steps, max_frames).round().astype(int))


def animate(games: Sequence[GameTrajectory], path: str | Path, *, box: Sequence[float],
            target: Sequence[float] | None = None, fps: int = 12, max_frames: int = 120,
            size: tuple[float, float] = (6.4, 4.8), dpi: int = 80) -> Path:
    """An animated 3-D view of the games side by side (``.gif`` or ``.mp4`` by ``path``'s
    suffix): the vehicles with their trails, step by step."""
    import imageio.v2 as imageio
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    fmt = path.suffix.lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"video format {fmt!r}: one of {', '.join(FORMATS)}")
    if not games:
        raise ValueError("animate: no game to draw")
    path.parent.mkdir(parents=True, exist_ok=True)
    longest = max(g.steps for g in games)
    n = len(games)
    fig = Figure(figsize=(size[0] * min(n, 2), size[1] * ((n + 1) // 2)), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    axes = [fig.add_subplot((n + 1) // 2, min(n, 2), k + 1, projection="3d") for k in range(n)]
    kwargs = {"duration": 1.0 / fps, "loop": 0} if fmt == "gif" else {
        "fps": fps, "codec": "libx264", "macro_block_size": 1}
    with imageio.get_writer(path, **kwargs) as writer:
        for t in _frames(longest, max_frames):
            for ax, g in zip(axes, games, strict=True):
                ax.cla()
                ax.set_xlim(0, box[0])
                ax.set_ylim(0, box[1])
                ax.set_zlim(0, box[2])
                s = min(int(t), g.steps)
                for i in range(g.hunters.shape[1]):
                    c = HUNTER_COLOURS[i % len(HUNTER_COLOURS)]
                    ax.plot(*g.hunters[: s + 1, i].T, color=c, lw=1.0)
                    ax.scatter(*g.hunters[s, i], color=c, s=18)
                ax.plot(*g.evader[: s + 1].T, color=EVADER_COLOUR, lw=1.5)
                ax.scatter(*g.evader[s], color=EVADER_COLOUR, s=28,
                           marker="*" if s == g.steps and g.outcome == Outcome.CAPTURED else "o")
                if target is not None:
                    ax.scatter(*target, color="k", marker="^", s=30)
                end = f", {g.outcome.name.lower()}" if s == g.steps else ""
                ax.set_title(f"step {s}/{g.steps}{end}", fontsize=9)
            canvas.draw()
            writer.append_data(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    return path


def html_viewer(games: Sequence[GameTrajectory], path: str | Path, *, box: Sequence[float],
                target: Sequence[float] | None = None, game: int = 0,
                max_frames: int = 200) -> Path:
    """One game in an interactive 3-D plotly view (rotate, zoom, a time slider, play),
    written as a self-contained HTML file (plotly.js inside: it opens offline)."""
    import plotly.graph_objects as go

    g = games[game]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [f"hunter {i}" for i in range(g.hunters.shape[1])] + ["evader"]
    colours = [HUNTER_COLOURS[i % len(HUNTER_COLOURS)] for i in range(g.hunters.shape[1])]
    colours.append(EVADER_COLOUR)
    paths = [g.hunters[:, i] for i in range(g.hunters.shape[1])] + [g.evader]

    def traces(s: int):
        out = []
        for name, c, p in zip(names, colours, paths, strict=True):
            out.append(go.Scatter3d(x=p[: s + 1, 0], y=p[: s + 1, 1], z=p[: s + 1, 2],
                                    mode="lines", line={"color": c, "width": 4}, name=name,
                                    legendgroup=name))
            out.append(go.Scatter3d(x=[p[s, 0]], y=[p[s, 1]], z=[p[s, 2]], mode="markers",
                                    marker={"color": c, "size": 5}, showlegend=False,
                                    legendgroup=name, hovertext=f"{name}, step {s}"))
        return out

    steps = _frames(g.steps, max_frames)
    static = []
    if target is not None:
        static.append(go.Scatter3d(x=[target[0]], y=[target[1]], z=[target[2]], mode="markers",
                                   marker={"color": "black", "symbol": "diamond", "size": 6},
                                   name="target T"))
    fig = go.Figure(data=traces(int(steps[-1])) + static,
                    frames=[go.Frame(data=traces(int(s)), name=str(int(s))) for s in steps])
    fig.update_layout(
        title=f"{len(names) - 1} hunters vs evader: {g.outcome.name.lower()} after {g.steps} "
              "steps",
        scene={"xaxis": {"range": [0, box[0]], "title": "x (m)"},
               "yaxis": {"range": [0, box[1]], "title": "y (m)"},
               "zaxis": {"range": [0, box[2]], "title": "z (m)"}, "aspectmode": "data"},
        updatemenus=[{"type": "buttons", "buttons": [
            {"label": "play", "method": "animate",
             "args": [None, {"frame": {"duration": 50}, "fromcurrent": True}]},
            {"label": "pause", "method": "animate",
             "args": [[None], {"mode": "immediate", "frame": {"duration": 0}}]}]}],
        sliders=[{"currentvalue": {"prefix": "step "}, "steps": [
            {"label": str(int(s)), "method": "animate",
             "args": [[str(int(s))], {"mode": "immediate", "frame": {"duration": 0}}]}
            for s in steps]}],
    )
    fig.write_html(path, include_plotlyjs=True, auto_play=False)
    return path


def render_games(eval_dir: str | Path, video_format: str = "gif") -> dict[str, str]:
    """The animation (``games.<video_format>``) and the viewer (``games.html``) of the
    games recorded in ``eval_dir/trajectories.npz``; returns their paths."""
    if video_format not in FORMATS:
        raise ValueError(f"video_format={video_format!r}: one of {', '.join(FORMATS)}")
    eval_dir = Path(eval_dir).resolve()  # (the summary links them from anywhere)
    src = eval_dir / "trajectories.npz"
    if not src.exists():
        raise FileNotFoundError(f"{src}: no recorded games (trajectories=0?)")
    games, box, target = load_trajectories(src)
    if not games:
        raise ValueError(f"{src}: no recorded games (trajectories=0?)")
    video = animate(games, eval_dir / f"games.{video_format}", box=box, target=target)
    viewer = html_viewer(games, eval_dir / "games.html", box=box, target=target)
    return {"video": str(video), "viewer": str(viewer)}
