"""Per-group metrics to CSV (always) and to wandb (optional, offline by default)."""

from __future__ import annotations

import csv
import math
import os
import warnings
from pathlib import Path
from typing import Any


class CSVWriter:
    """Appends rows to a CSV file; new columns are added by rewriting the header.

    Every rewrite (a resume dropping the rows after its checkpoint, a header that grows)
    goes through a temporary file in the same folder and an atomic rename: an interrupt at
    any moment leaves the old file or the new one, never a cut one.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fields: list[str] = []
        self.rows: list[dict[str, Any]] = []

    def __len__(self) -> int:
        return len(self.rows)

    def truncate(self, n_rows: int) -> None:
        """Continue an existing file from its first ``n_rows`` rows (a resumed run: rows
        written after its checkpoint are dropped, as they will be written again)."""
        if not self.path.exists():
            if n_rows:  # (a ValueError: rcmac-train reports it in one line, status 2)
                raise ValueError(f"{self.path}: missing, but the checkpoint counts {n_rows} "
                                 "rows in it; put the file back to resume this run")
            return
        with self.path.open(newline="") as f:
            reader = csv.DictReader(f)
            self.fields = list(reader.fieldnames or [])
            self.rows = [dict(r) for _, r in zip(range(n_rows), reader, strict=False)]
            more = next(reader, None) is not None
        if len(self.rows) < n_rows:
            raise ValueError(f"{self.path}: {len(self.rows)} rows, the checkpoint counts {n_rows}")
        if more:  # rows written after the checkpoint: dropped (atomically)
            self._rewrite()

    def _rewrite(self) -> None:
        """The whole file from ``self.rows``, replaced atomically."""
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            with tmp.open("w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self.fields)
                w.writeheader()
                w.writerows(self.rows)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def write(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        new = [k for k in row if k not in self.fields]
        if new or not self.path.exists():
            self.fields += new
            self._rewrite()
        else:
            with self.path.open("a", newline="") as f:
                csv.DictWriter(f, fieldnames=self.fields).writerow(row)


class MetricsLogger:
    """``metrics/train.csv`` (one row per log step), ``metrics/episodes.csv`` (one per episode).

    With ``backend="wandb"`` the same scalars go to a wandb run (``mode="offline"``
    needs no account or network). If wandb fails, training goes on with CSV and
    says so once.
    """

    def __init__(self, run_dir: Path, cfg, config_dict: dict | None = None,
                 resume: dict | None = None):
        self.run_dir = Path(run_dir)
        self.train = CSVWriter(self.run_dir / "metrics" / "train.csv")
        self.episodes = CSVWriter(self.run_dir / "metrics" / "episodes.csv")
        if resume is not None:
            self.train.truncate(resume["rows"]["train"])
            self.episodes.truncate(resume["rows"]["episodes"])
        self.wandb_run = None
        self.run_id = None
        if cfg.backend == "wandb" and cfg.mode != "disabled":
            try:
                import wandb

                run_id = resume.get("run_id") if resume else None
                self.wandb_run = wandb.init(
                    project=cfg.project, entity=cfg.entity, mode=cfg.mode, name=cfg.run_name,
                    tags=list(cfg.tags), dir=str(self.run_dir), config=config_dict,
                    # a resumed run continues its own wandb run, never another one
                    id=run_id, resume="allow" if run_id else None,
                    settings=wandb.Settings(init_timeout=cfg.init_timeout_s, silent=True),
                )
                self.run_id = self.wandb_run.id
            except Exception as err:  # never let logging stop training
                warnings.warn(f"wandb could not start ({type(err).__name__}: {err}); "
                              "logging to CSV only", stacklevel=2)
                self.wandb_run = None

    def log(self, row: dict[str, Any], step: int) -> None:
        clean = {k: (float(v) if hasattr(v, "item") else v) for k, v in row.items()}
        self.train.write(clean)
        self._wandb({k: v for k, v in clean.items() if _is_number(v)}, step)

    def log_episodes(self, rows: list[dict[str, Any]]) -> None:
        for r in rows:
            self.episodes.write(r)

    def _wandb(self, data: dict, step: int) -> None:
        if self.wandb_run is None:
            return
        try:
            self.wandb_run.log(data, step=step)
        except Exception as err:
            warnings.warn(f"wandb logging failed ({type(err).__name__}: {err}); "
                          "continuing with CSV only", stacklevel=2)
            self.wandb_run = None

    def rows(self) -> dict[str, int]:
        """Rows written so far (a checkpoint keeps them, for :meth:`CSVWriter.truncate`)."""
        return {"train": len(self.train), "episodes": len(self.episodes)}

    def finish(self) -> None:
        if self.wandb_run is not None:
            try:
                self.wandb_run.finish()
            except Exception:  # pragma: no cover
                pass


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v))
