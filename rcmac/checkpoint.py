"""Checkpoints: written atomically, found in run folders, read with errors that name the file.

A checkpoint is one ``torch.save`` file holding a dict with a ``format_version``. It is
read with ``torch.load(weights_only=True)`` and an explicit allowlist of the few types
rcmac writes besides tensors and plain containers (:func:`allowed_globals`: the NumPy RNG
state and TensorDicts); before that, the file's pickle is scanned without running it, and
a file naming anything else is refused by name: nothing from a checkpoint file is ever
executed. A run
folder of ``rcmac-train`` keeps them in ``checkpoints/`` (``final.pt`` at the end,
``latest.pt`` the newest). Everything that reads checkpoints (evaluation, resume, warm
starts) goes through :func:`load_checkpoint`, :func:`find_checkpoint` and
:func:`run_dir_of`, so that "which file" and "whose run" are decided in one place.
"""

from __future__ import annotations

import errno
import os
import pickle
import shutil
import stat
import tempfile
import zipfile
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


def allowed_globals() -> list:
    """The non-tensor types a checkpoint of rcmac may hold (beyond what torch's weights-only
    loader accepts anyway): the NumPy RNG state (an ndarray) and TensorDicts (the replay,
    the collector's current step)."""
    import numpy as np
    from tensordict import TensorDict
    from tensordict._reductions import _make_td

    core = getattr(np, "_core", None) or np.core
    return [core.multiarray._reconstruct, np.ndarray, np.dtype,
            type(np.dtype("uint32")), TensorDict, _make_td]


def _global_name(obj) -> str:
    return f"{obj.__module__}.{obj.__qualname__}"


def _check_globals(path: Path) -> None:
    """Refuse a file whose pickle names a global outside the allowlist, by scanning it
    (nothing is unpickled or run)."""
    try:
        found = torch.serialization.get_unsafe_globals_in_checkpoint(path)
    except Exception as err:
        raise CheckpointError(f"{path}: cannot be read as a checkpoint (truncated or not a "
                              f"torch file): {type(err).__name__}: {err}") from err
    allowed = {_global_name(g) for g in allowed_globals()}
    # numpy 1 spells its core module without the underscore
    allowed |= {n.replace("numpy._core.", "numpy.core.") for n in allowed}
    bad = sorted(set(found) - allowed)
    if bad:
        raise CheckpointError(
            f"{path}: refused: it names {', '.join(bad)}, which rcmac never writes into a "
            "checkpoint (loading it could run code); nothing from it was run")


def save_checkpoint(state: dict[str, Any], path: str | Path) -> Path:
    """Write ``state`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise CheckpointError(_write_error(path, err)) from err
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as any other output (mkstemp makes it 0600)
        with os.fdopen(fd, "wb") as f:
            torch.save({"format_version": FORMAT_VERSION, **state}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except (OSError, RuntimeError) as err:  # disk full, quota, permissions
        Path(tmp).unlink(missing_ok=True)
        raise CheckpointError(_write_error(path, err)) from err
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _write_error(path: Path, err: BaseException) -> str:
    """One line naming the file and the cause of a failed checkpoint write."""
    if isinstance(err, OSError) and err.errno == errno.ENOSPC:
        cause = "no space left on the device"
    elif isinstance(err, OSError) and err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        cause = f"{err.strerror}; make the folder writable or choose another"
    else:
        cause = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        try:
            free = shutil.disk_usage(path.parent).free
            cause += f"; {free / 2**20:.0f} MB free there (disk full?)"
        except OSError:
            pass
    return (f"{path}: the checkpoint could not be written ({cause}); the previous checkpoint "
            "is intact: free space (a run needs room for train.keep_checkpoints + 1 "
            "checkpoints), then continue with rcmac-train resume=RUN")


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
    unreadable = f"{path}: cannot be read as a checkpoint (truncated or not a torch file)"
    try:
        mode = path.stat().st_mode
        if not stat.S_ISREG(mode):
            raise CheckpointError(f"{path}: not a regular file (a device, pipe or socket); "
                                  "pass a checkpoint file or a run folder")
        zipped = zipfile.is_zipfile(path)
    except OSError as err:
        raise CheckpointError(f"{path}: cannot be read: {err.strerror or err}") from err
    if not zipped:  # the legacy (pickle-only) torch format is refused unread
        raise CheckpointError(f"{unreadable}: not a zip archive")
    _check_globals(path)
    try:
        with torch.serialization.safe_globals(allowed_globals()):
            state = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as err:
        raise CheckpointError(f"{path}: refused by the weights-only loader (it holds "
                              f"something rcmac never writes): {str(err).splitlines()[0]}"
                              ) from err
    except Exception as err:
        raise CheckpointError(f"{unreadable}: {type(err).__name__}: {err}") from err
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
