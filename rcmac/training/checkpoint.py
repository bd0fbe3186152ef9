"""Checkpoints: written atomically, read with errors that name the file and the problem."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import torch

FORMAT_VERSION = 2  # 2: adds what an exact resume needs (RNG, replay, games, log rows)
READABLE_VERSIONS = (1, 2)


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


def load_checkpoint(path: str | Path, map_location="cpu") -> dict[str, Any]:
    """Read a checkpoint; raise :class:`CheckpointError` naming the file and what is wrong."""
    path = Path(path)
    if path.is_dir():
        for candidate in (path / "checkpoints" / "final.pt", path / "checkpoints" / "latest.pt",
                          path / "final.pt", path / "latest.pt"):
            if candidate.exists():
                path = candidate
                break
        else:
            raise CheckpointError(f"{path}: no checkpoints/final.pt or checkpoints/latest.pt in "
                                  "this folder; pass the run folder or a .pt file")
    if not path.exists():
        raise CheckpointError(f"{path}: checkpoint file not found")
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


def link_or_copy(src: Path, dst: Path) -> Path:
    """Make ``dst`` the same file as ``src`` (a hard link, else a copy), replacing it
    atomically: a reader never sees a half-written ``dst``."""
    src, dst = Path(src), Path(dst)
    tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    try:
        os.link(src, tmp)
    except OSError:
        import shutil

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
