"""What reaches the remote loggers: the test results, figures and the final checkpoint
(wandb), a sweep's wandb group, TensorBoard through torchrl's logger, and
progress bars only on a terminal."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rcmac.training.config import LoggerConfig
from rcmac.training.logging import MetricsLogger, _flatten

ROOT = Path(__file__).resolve().parents[1]


def test_flatten_keeps_the_numbers_of_nested_results():
    flat = _flatten({"capture_rate": 0.5, "players": {"hunters": "rcmac"}, "ci": [0.1, 0.9],
                     "vs_scripted": {"hunters_vs_potential": {"capture_rate": 0.25}},
                     "deterministic": False, "mean_steps_to_capture": None})
    assert flat == {"capture_rate": 0.5, "vs_scripted/hunters_vs_potential/capture_rate": 0.25}


def test_tensorboard_backend_writes_scalars_and_results(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    log = MetricsLogger(tmp_path, LoggerConfig(backend="tensorboard"))
    log.log({"capture_rate": 0.25, "hunters/loss_actor": 1.5}, step=64)
    log.log_results({"capture_rate": 0.75}, figures=[])
    log.finish()
    acc = EventAccumulator(str(tmp_path / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"capture_rate", "hunters/loss_actor", "test/capture_rate"} <= tags
    assert acc.Scalars("capture_rate")[0].step == 64
    assert acc.Scalars("test/capture_rate")[0].value == pytest.approx(0.75)
    assert (tmp_path / "metrics" / "train.csv").exists()  # CSV is still written


class _RecordingRun:
    """Stands in for a wandb run: records what the logger hands it."""

    id = "abc123"

    def __init__(self):
        self.summary, self.logged, self.artifacts = {}, [], []

    def log(self, data, step=None):
        self.logged.append(data)

    def log_artifact(self, art, aliases=()):
        self.artifacts.append((art, list(aliases)))

    def finish(self):
        pass


def test_wandb_run_gets_the_group_and_job_type_offline(tmp_path):
    log = MetricsLogger(tmp_path, LoggerConfig(backend="wandb", mode="offline", group="sweep7"))
    assert log.wandb_run is not None  # offline: no account, no network
    assert log.wandb_run.group == "sweep7" and log.wandb_run.job_type == "train"
    log.finish()


def test_results_reach_wandb_summary_images_and_artifact(tmp_path):
    import wandb
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().plot([0, 1])
    fig.savefig(tmp_path / "curves.png")
    ckpt = tmp_path / "final.pt"
    ckpt.write_bytes(b"weights")
    log = MetricsLogger(tmp_path, LoggerConfig(backend="csv"))
    log.wandb_run = run = _RecordingRun()
    log.log_results({"capture_rate": 0.6, "vs_scripted": {"hunters_vs_straight":
                                                          {"capture_rate": 0.9}}},
                    figures=[tmp_path / "curves.png"], checkpoint=ckpt)
    assert run.summary == {"test/capture_rate": 0.6,
                           "test/vs_scripted/hunters_vs_straight/capture_rate": 0.9}
    assert isinstance(run.logged[0]["figures/curves"], wandb.Image)
    art, aliases = run.artifacts[0]
    assert art.name == "checkpoint-abc123" and art.type == "model" and aliases == ["final"]
    assert "final.pt" in art.manifest.entries and art.metadata["capture_rate"] == 0.6


def test_the_panel_during_training_reaches_wandb_as_capture_rates(tmp_path):
    log = MetricsLogger(tmp_path, LoggerConfig(backend="csv"))
    log.wandb_run = run = _RecordingRun()
    log.log_panel({"hunters_vs_straight@0": {"episodes": 50, "capture_rate": 0.9,
                                             "capture_rate_ci95": [0.8, 0.95]},
                   "evader_vs_intercept@10": {"episodes": 50, "capture_rate": 0.25},
                   "hunters_score": 0.9, "score": 0.575}, step=4096)
    assert run.logged == [{"panel/hunters_vs_straight@0": 0.9,
                           "panel/evader_vs_intercept@10": 0.25,
                           "panel/hunters_score": 0.9, "panel/score": 0.575}]
    assert not (tmp_path / "metrics" / "train.csv").exists()  # train.csv holds no panel row


def test_the_training_job_hands_its_results_to_the_logger(tmp_path, monkeypatch):
    """run_training logs the test results before the logger is finished (not after)."""
    from hydra import compose, initialize_config_dir

    from rcmac.cli import CONF_DIR, run_training
    from tests.conftest import TINY_RUN

    calls = []
    monkeypatch.setattr(MetricsLogger, "log_results",
                        lambda self, summary, figures, checkpoint=None: calls.append(
                            ("results", summary["capture_rate"], [p.name for p in figures],
                             Path(checkpoint).name)))
    finish = MetricsLogger.finish
    monkeypatch.setattr(MetricsLogger, "finish",
                        lambda self: (calls.append(("finish",)), finish(self)))
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        cfg = compose("config", overrides=[*TINY_RUN, "eval.episodes=2", f"run_dir={tmp_path}"])
    summary = run_training(cfg)
    assert calls[0] == ("results", summary["capture_rate"],
                        ["training_curves.png", "trajectories.png"], "final.pt")
    assert calls[-1] == ("finish",)


@pytest.mark.parametrize("tty", [False])
def test_no_progress_bar_off_a_terminal_but_one_line_per_interval(tmp_path, tty):
    from tests.conftest import TINY_RUN

    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONWARNINGS": "ignore"}
    args = [o for o in TINY_RUN if not o.startswith("train.progress")]
    out = subprocess.run([sys.executable, "-c", "from rcmac.cli import train; train()", *args,
                          "train.progress=true", "eval.episodes=2", f"hydra.run.dir={tmp_path}"],
                         capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "\r" not in out.stderr and "it/s" not in out.stderr  # no bar redraws in the log
    lines = [line for line in out.stdout.splitlines() if line.startswith("training: ")
             and "episodes" in line and "frames/s" in line and "capture" in line]
    assert len(lines) >= 2  # train.log_every_batches=2: a line per interval


def test_the_runs_of_a_sweep_share_its_folder_name_as_wandb_group(monkeypatch):
    from types import SimpleNamespace

    from hydra.core.hydra_config import HydraConfig

    import rcmac.cli as cli

    monkeypatch.setattr(cli, "_multirun", lambda: True)
    monkeypatch.setattr(HydraConfig, "get", staticmethod(
        lambda: SimpleNamespace(sweep=SimpleNamespace(dir="multirun/2026-12-15_10-00-00"))))
    assert cli._sweep_group() == "2026-12-15_10-00-00"
    monkeypatch.setattr(cli, "_multirun", lambda: False)
    assert cli._sweep_group() is None
