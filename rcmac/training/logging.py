"""Per-group metrics to CSV (always) and to wandb (optional, offline by default) or
TensorBoard (through torchrl's logger); the test results, figures and final checkpoint
to wandb at the end of a run."""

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
                    group=getattr(cfg, "group", None), job_type=getattr(cfg, "job_type", None),
                    # a resumed run continues its own wandb run, never another one
                    id=run_id, resume="allow" if run_id else None,
                    settings=wandb.Settings(init_timeout=cfg.init_timeout_s, silent=True),
                )
                self.run_id = self.wandb_run.id
            except Exception as err:  # never let logging stop training
                warnings.warn(f"wandb could not start ({type(err).__name__}: {err}); "
                              "logging to CSV only", stacklevel=2)
                self.wandb_run = None

        self.tensorboard = None
        if cfg.backend == "tensorboard":
            from torchrl.record.loggers import TensorboardLogger

            self.tensorboard = TensorboardLogger(exp_name="", log_dir=str(self.run_dir /
                                                                         "tensorboard"))

    def log(self, row: dict[str, Any], step: int) -> None:
        clean = {k: (float(v) if hasattr(v, "item") else v) for k, v in row.items()}
        self.train.write(clean)
        numbers = {k: v for k, v in clean.items() if _is_number(v)}
        self._wandb(numbers, step)
        if self.tensorboard is not None:
            self.tensorboard.log_metrics(numbers, step=step)

    def log_results(self, summary: dict[str, Any], figures: list[Path],
                    checkpoint: Path | None = None) -> None:
        """The run's result, once at the end: the test summary (and the scripted-panel
        results, ``vs_scripted/<group>_vs_<policy>/...``) as wandb summary metrics (or
        TensorBoard scalars), the figures as images, the final checkpoint as an artifact."""
        flat = _flatten(summary)
        if self.tensorboard is not None:
            for k, v in flat.items():
                self.tensorboard.log_scalar(f"test/{k}", v, step=0)
        if self.wandb_run is None:
            return
        try:
            import wandb

            for k, v in flat.items():
                self.wandb_run.summary[f"test/{k}"] = v
            images = {f"figures/{p.stem}": wandb.Image(str(p)) for p in figures if p.exists()}
            if images:
                self.wandb_run.log(images)
            if checkpoint is not None and Path(checkpoint).exists():
                art = wandb.Artifact(f"checkpoint-{self.wandb_run.id}", type="model",
                                     metadata={k: flat[k] for k in ("capture_rate",
                                                                    "escape_rate") if k in flat})
                art.add_file(str(checkpoint), name="final.pt")
                self.wandb_run.log_artifact(art, aliases=["final"])
        except Exception as err:  # never let logging stop a finished run
            warnings.warn(f"wandb could not take the results ({type(err).__name__}: {err})",
                          stacklevel=2)

    def log_panel(self, results: dict[str, Any], step: int) -> None:
        """The fixed-opponent panel during training (docs/training.md#the-panel) to wandb and
        TensorBoard as ``panel/<cell>`` capture rates and ``panel/<group>_score`` (the run
        folder keeps every cell in ``metrics/panel.jsonl``; train.csv's columns stay those
        of the training rows)."""
        numbers = {}
        for k, v in results.items():
            if isinstance(v, dict) and _is_number(v.get("capture_rate")):
                numbers[f"panel/{k}"] = float(v["capture_rate"])
            elif _is_number(v) and not isinstance(v, bool):
                numbers[f"panel/{k}"] = float(v)
        self._wandb(numbers, step)
        if self.tensorboard is not None:
            self.tensorboard.log_metrics(numbers, step=step)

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
        if self.tensorboard is not None:
            self.tensorboard.experiment.flush()
        if self.wandb_run is not None:
            try:
                self.wandb_run.finish()
            except Exception:  # pragma: no cover
                pass


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v))


def _flatten(d: dict, prefix: str = "") -> dict[str, float]:
    """The numbers of a nested summary as ``a/b/c`` keys (lists and strings left out)."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}/"))
        elif isinstance(v, bool):
            continue
        elif _is_number(v):
            out[f"{prefix}{k}"] = v
    return out
