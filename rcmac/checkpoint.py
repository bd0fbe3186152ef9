"""Checkpoints: written atomically, found in run folders, read with errors that name the file.

A checkpoint is one ``torch.save`` file holding a dict with a ``format_version``. A run
folder of ``rcmac-train`` keeps them in ``checkpoints/`` (``final.pt`` at the end,
``latest.pt`` the newest). Everything that reads checkpoints (evaluation, resume, warm
starts) goes through :func:`load_checkpoint`, :func:`find_checkpoint` and
:func:`run_dir_of`, so that "which file" and "whose run" are decided in one place.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

FORMAT_VERSION = 2  # 2: adds what an exact resume needs (RNG, replay, games, log rows)
READABLE_VERSIONS = (1, 2)
#: what a checkpoint must hold to be resumed (not only evaluated or used as a warm start)
RESUME_KEYS = ("rng", "env", "buffers", "tracker", "log_rows")


class CheckpointError(RuntimeError):
    """A checkpoint is missing, truncated or incompatible."""


def save_checkpoint(state: dict[str, Any], path: str | Path) -> Path:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save({"format_version": FORMAT_VERSION, **state}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def find_checkpoint(path: str | Path, prefer: Sequence[str] = ("final", "latest")) -> Path:
    """The checkpoint file that ``path`` names: the file itself, or in a run folder (or its
    ``checkpoints/``) the first of ``prefer`` (``final.pt``, then ``latest.pt``) that exists."""
    path = Path(path)
    if not path.is_dir():
        if not path.exists():
            raise CheckpointError(f"{path}: checkpoint file not found")
        return path
    for name in prefer:
        for folder in (path / "checkpoints", path):
            if (folder / f"{name}.pt").exists():
                return folder / f"{name}.pt"
    names = " or ".join(f"checkpoints/{n}.pt" for n in prefer)
    raise CheckpointError(f"{path}: no {names} in this folder; pass a run folder of "
                          "rcmac-train or a checkpoint file")


def run_dir_of(checkpoint: str | Path) -> Path:
    """The run folder a checkpoint file belongs to (the parent of its ``checkpoints/``)."""
    ckpt = Path(checkpoint).resolve()
    return ckpt.parent.parent if ckpt.parent.name == "checkpoints" else ckpt.parent


def load_checkpoint(path: str | Path, map_location="cpu",
                    prefer: Sequence[str] = ("final", "latest")) -> dict[str, Any]:
    """Read a checkpoint (a file, or a run folder: see :func:`find_checkpoint`); raise
    :class:`CheckpointError` naming the file and what is wrong. ``state["path"]`` is the
    file read."""
    path = find_checkpoint(path, prefer)
    try:
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as err:
        raise CheckpointError(f"{path}: cannot be read as a checkpoint (truncated or not a "
                              f"torch file): {type(err).__name__}: {err}") from err
    if not isinstance(state, dict) or "format_version" not in state:
        raise CheckpointError(f"{path}: not an rcmac checkpoint (no format_version)")
    if state["format_version"] not in READABLE_VERSIONS:
        raise CheckpointError(f"{path}: checkpoint format {state['format_version']}, this "
                              f"version of rcmac reads formats {READABLE_VERSIONS}")
    state["path"] = str(path)
    return state


def load_resumable(path: str | Path, map_location="cpu") -> dict[str, Any]:
    """The checkpoint to resume a run from: ``RUN_DIR`` (its ``checkpoints/latest.pt``) or a
    ``.pt`` file that holds everything an exact resume needs."""
    state = load_checkpoint(path, map_location=map_location, prefer=("latest",))
    missing = [k for k in RESUME_KEYS if k not in state]
    if missing:
        raise CheckpointError(f"{state['path']}: holds no {', '.join(missing)}; it can be "
                              "evaluated or used as algo.<group>.checkpoint, not resumed")
    return state


def link_or_copy(src: Path, dst: Path) -> Path:
    """Make ``dst`` the same file as ``src`` (a hard link, else a copy), replacing it
    atomically: a reader never sees a half-written ``dst``."""
    src, dst = Path(src), Path(dst)
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.link(src, tmp)
    except OSError:
        shutil.copyfile(src, tmp)
    os.replace(tmp, dst)
    return dst


def keep_newest(folder: Path, pattern: str, keep: int) -> list[Path]:
    """Delete all but the ``keep`` newest (by name) files matching ``pattern``; return those
    deleted."""
    files = sorted(Path(folder).glob(pattern))
    old = files[:-keep] if keep > 0 else files
    for f in old:
        f.unlink(missing_ok=True)
    return old
