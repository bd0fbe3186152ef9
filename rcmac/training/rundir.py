"""One owner per run folder: a lock file, refusal of a fresh run over an existing one, and
the cleanup of what a killed writer left behind.

``RUN/.rcmac.lock`` holds the owner's PID, host, start time and command, and an exclusive
``flock`` for as long as the owner lives: the kernel drops it when the process ends, however
it ends, so a lock left by a killed run is stale by construction and is taken over. Where
the file system has no ``flock``, a lock whose PID is alive on this host (or that was written
by another host) is respected. A process may claim its own folder more than once (a
trainer that resumes in the same process); the lock goes when the last claim is released.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
import weakref
from pathlib import Path

from rcmac.training.config import ConfigError

LOCK_NAME = ".rcmac.lock"
#: what only a run of rcmac-train writes into its folder
RUN_MARKERS = ("checkpoints", "metrics", "config.yaml")

_held: dict[Path, list] = {}  # folder -> [open lock file, number of claims]


class RunFolderError(ConfigError):
    """The run folder is in use, or holds another run (status 2, like a config error)."""


def _owner(path: Path) -> dict:
    try:
        return json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        return {}


def _describe(owner: dict) -> str:
    if not owner:
        return "another process"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(owner.get("started", 0)))
    return f"pid {owner.get('pid')} on {owner.get('host')} (since {since})"


def _alive(owner: dict) -> bool:
    if not owner:
        return False
    if owner.get("host") != socket.gethostname():
        return True  # cannot tell: respect it
    try:
        os.kill(int(owner["pid"]), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, KeyError, ValueError, TypeError):
        return True
    return int(owner["pid"]) != os.getpid()


def holds_run(run_dir: Path) -> bool:
    """Whether ``run_dir`` already holds (part of) a run of rcmac-train."""
    return any((Path(run_dir) / m).exists() for m in RUN_MARKERS)


def run_finished(run_dir: str | Path) -> bool:
    """Whether the run in ``run_dir`` has trained and played all its test games: its
    ``eval/summary.json`` is the complete one (written last, with the training's numbers;
    the test games write a first one before the scripted opponents and the panel)."""
    f = Path(run_dir) / "eval" / "summary.json"
    try:
        return "training_wall_time_s" in json.loads(f.read_text())
    except (OSError, ValueError, TypeError):
        return False


def held_elsewhere(run_dir: str | Path) -> bool:
    """Whether another process holds ``run_dir``'s lock now."""
    run_dir = Path(run_dir).resolve()
    lock = run_dir / LOCK_NAME
    if run_dir in _held or not lock.exists():
        return False
    try:
        with open(lock) as f:
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return _alive(_owner(lock))
    return False


def remove_temp_files(run_dir: Path) -> list[Path]:
    """Delete the temporary files a killed writer left in ``checkpoints/`` and ``metrics/``
    (only their owner writes there, and it holds the lock); return them."""
    gone = []
    for sub in ("checkpoints", "metrics"):
        for f in (Path(run_dir) / sub).glob(".*.tmp"):
            f.unlink(missing_ok=True)
            gone.append(f)
    return gone


def claim_run_dir(run_dir: str | Path, *, fresh: bool, owner: object | None = None):
    """Take ``run_dir`` for this process; return a release function (also called when
    ``owner`` is garbage-collected, and at exit).

    Raises :class:`RunFolderError` if another live process holds the folder, or if ``fresh``
    (a new run, not a resume) and the folder already holds a run.
    """
    run_dir = Path(run_dir).resolve()
    held = _held.get(run_dir)
    if held is not None:
        if fresh and holds_run(run_dir):
            raise _holds_run(run_dir)
        held[1] += 1
    else:
        lock = run_dir / LOCK_NAME
        try:
            f = open(lock, "a+")  # noqa: SIM115 (kept open while the run lives)
        except OSError as err:
            raise RunFolderError(f"{lock}: cannot be written ({err.strerror}); choose a "
                                 "folder this user can write (hydra.run.dir=...)") from err
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.close()
            raise RunFolderError(
                f"{run_dir}: in use by {_describe(_owner(lock))}; wait for that run to end "
                "(or stop it: it checkpoints on SIGTERM, then resume it), or give this one "
                "another folder (hydra.run.dir=...)") from None
        except OSError:  # no flock on this file system: trust the recorded owner
            if _alive(_owner(lock)):
                f.close()
                raise RunFolderError(f"{run_dir}: in use by {_describe(_owner(lock))}; wait "
                                     "for it, or give this run another folder") from None
        if fresh and holds_run(run_dir):
            _unlock(f)
            raise _holds_run(run_dir)
        f.seek(0)
        f.truncate()
        f.write(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                            "started": time.time(), "command": " ".join(sys.argv)}) + "\n")
        f.flush()
        _held[run_dir] = [f, 1]
        remove_temp_files(run_dir)

    released = []

    def release() -> None:
        if released:
            return
        released.append(True)
        entry = _held.get(run_dir)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] == 0:
            del _held[run_dir]
            _unlock(entry[0], clear=True)

    if owner is not None:
        weakref.finalize(owner, release)
    return release


def _holds_run(run_dir: Path) -> RunFolderError:
    found = ", ".join(m for m in RUN_MARKERS if (run_dir / m).exists())
    return RunFolderError(f"{run_dir}: already holds a run ({found}); continue it with "
                          f"rcmac-train resume={run_dir}, or start the new run in another "
                          "folder (hydra.run.dir=...)")


def _unlock(f, clear: bool = False) -> None:
    try:
        if clear:  # (for file systems without flock: no owner recorded any more)
            f.seek(0)
            f.truncate()
        fcntl.flock(f, fcntl.LOCK_UN)
    except OSError:
        pass
    finally:
        f.close()
