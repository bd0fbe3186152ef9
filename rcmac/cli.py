"""Hydra entry points: ``rcmac-train`` (also ``python -m rcmac.train``) and ``rcmac-eval``."""

from __future__ import annotations

import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

import hydra
from omegaconf import DictConfig

from rcmac.checkpoint import CheckpointError, load_resumable, run_dir_of
from rcmac.resources import conf_dir
from rcmac.training.config import register_configs

CONF_DIR = str(conf_dir())  # the repository's conf/, or the copy inside an installed wheel
register_configs()


def compose_config(overrides: Sequence[str] = (), config_name: str = "config",
                   return_hydra_config: bool = False) -> DictConfig:
    """``rcmac.api.compose`` (docs/python.md), here at the command-line edge so that
    ``rcmac-campaign`` composes its runs' configs as ``rcmac-train`` does."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    overrides = list(overrides)
    if config_name == "config" and not any(o.split("=")[0].lstrip("+~") == "run_dir"
                                           for o in overrides):
        overrides.append("run_dir=.")  # (the config's default needs a Hydra run to resolve)
    was = GlobalHydra.instance().is_initialized()
    if was:  # e.g. inside a Hydra app: compose beside it, then put it back
        saved = GlobalHydra.instance().hydra
        GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3",
                                   job_name=f"rcmac-{'train' if config_name == 'config' else 'eval'}"):
            cfg = hydra_compose(config_name=config_name, overrides=overrides,
                                return_hydra_config=return_hydra_config)
    finally:
        if was:
            GlobalHydra.instance().initialize(saved)
    return cfg


#: what ``rcmac-train resume=RUN_DIR ...`` may change; everything else is the run's own
RESUMABLE = ("train.episodes", "train.max_frames", "train.max_minutes", "train.progress",
             "train.checkpoint_every_min", "train.checkpoint_every_batches",
             "train.keep_checkpoints", "train.log_every_batches", "train.stop_capture_rate",
             "train.capture_window", "eval.", "logger.mode",
             "logger.init_timeout_s", "resume")


def resume_config(cfg: DictConfig, state: dict, overrides: list[str]) -> DictConfig:
    """The config of a resumed run: the checkpoint's own, with the budget, evaluation and
    logging keys that ``overrides`` (the command line) name taken from ``cfg``."""
    from omegaconf import OmegaConf

    from rcmac.training.config import ConfigError

    saved = OmegaConf.create(state["config"])
    for o in overrides:
        key = o.partition("=")[0].lstrip("+~")
        if key.startswith("hydra") or key == "resume":
            continue
        if not any(key == a or (a.endswith(".") and key.startswith(a)) for a in RESUMABLE):
            raise ConfigError(
                f"{key}: a resumed run keeps its own config; only the budget, evaluation and "
                f"logging keys can change ({', '.join(a.rstrip('.') for a in RESUMABLE[:-1])})")
        OmegaConf.update(saved, key, OmegaConf.select(cfg, key), merge=True, force_add=True)
    saved.resume = str(state["path"])
    saved.run_dir = str(run_dir_of(state["path"]))
    return saved


def _task_overrides() -> list[str]:
    try:
        from hydra.core.hydra_config import HydraConfig

        return list(HydraConfig.get().overrides.task)
    except ValueError:  # not under @hydra.main (called from Python)
        return []


def run_training(cfg: DictConfig, overrides: list[str] | None = None) -> dict:
    """Train both groups, draw the curves, play the test episodes; return the test summary.

    With ``resume=RUN_DIR`` (or a checkpoint file) the run continues from its newest
    checkpoint, in its own folder, exactly where it stopped; of ``overrides`` (default: the
    command line's) it takes the budget, evaluation and logging keys.
    """
    from rcmac.training.config import ConfigError, validate_config
    from rcmac.training.memory import check_memory
    from rcmac.training.trainer import Trainer

    state = None
    if cfg.get("resume"):
        # read on the CPU (RNG states must stay there); the trainer moves the rest
        state = load_resumable(cfg.resume, map_location="cpu")
        cfg = resume_config(cfg, state, _task_overrides() if overrides is None else overrides)
    validate_config(cfg)
    check_memory(cfg)  # the replay, games and networks fit, before any is allocated
    group = _sweep_group()
    if group and cfg.logger.get("group", "missing") is None:  # one sweep, one wandb group
        cfg.logger.group = group
    try:
        trainer = Trainer(cfg, resume=state)
    except ValueError as err:  # the config is valid alone but not for this game or file
        raise ConfigError(str(err).splitlines()[0]) from err
    state = None  # (the replay in it is in the trainer's buffers now)
    try:
        train_summary = trainer.train(finish_logger=False)
        run = trainer.run_dir
        summary = _test_and_summarize(cfg, trainer, train_summary)
        trainer.logger.log_results(summary, sorted((run / "figures").glob("*.png")),
                                   run / "checkpoints" / "final.pt")
    finally:
        trainer.logger.finish()
    return summary


def _sweep_group() -> str | None:
    """The sweep folder's name under ``--multirun`` (the wandb group of its runs)."""
    if not _multirun():
        return None
    from hydra.core.hydra_config import HydraConfig

    return Path(HydraConfig.get().sweep.dir).name


def _test_and_summarize(cfg: DictConfig, trainer, train_summary: dict) -> dict:
    """The curves, the test episodes and the printed summary of a trained run."""
    from rcmac.evaluation.curves import plot_training_curves
    from rcmac.evaluation.evaluate import evaluate_against_scripted, evaluate_algorithms

    run = trainer.run_dir
    if (run / "metrics" / "episodes.csv").exists():
        plot_training_curves(run / "metrics" / "episodes.csv",
                             run / "figures" / "training_curves.png",
                             title=f"scenario {trainer.env.scenario.name}: training")
    else:
        print("no training episode ended within the budget: no training curves drawn")
    e = cfg.eval
    summary = evaluate_algorithms(
        cfg, trainer.algos, episodes=e.episodes, deterministic=e.deterministic,
        hunters=e.hunters, evader=e.evader, trajectories=e.trajectories, seed=e.seed,
        device=cfg.device, out_dir=run / "eval", figures_dir=run / "figures",
        start_jitter=e.start_jitter)
    if e.deterministic and not summary["start_jitter"]:
        print("rcmac-train: eval.deterministic=true at the fixed start: the players' mean "
              "actions make every test game the same game (and the panel's @0 cells one game "
              "each); set eval.start_jitter (e.g. 10) for games that differ", file=sys.stderr)
    if e.scripted_opponents:
        summary["vs_scripted"] = evaluate_against_scripted(
            cfg, trainer.algos, episodes=e.scripted_episodes, seed=e.seed, device=cfg.device,
            deterministic=e.deterministic, out_dir=run / "eval_vs_scripted",
            start_jitter=e.start_jitter)
    if e.panel:
        summary["panel"] = final_panel(cfg, trainer, run)
    summary["first_capture_episode_training"] = train_summary.get("first_capture_episode")
    summary["training_wall_time_s"] = train_summary["wall_time_s"]
    summary["training_episodes"] = train_summary["episodes"]
    for key in ("frames_per_s", "updates_per_s", "other_share", "time_to_capture_rate_s"):
        summary[f"training_{key}"] = train_summary.get(key)
    (run / "eval" / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"\nrun folder: {run}")
    print(f"  checkpoints: {run / 'checkpoints'}\n  metrics:     {run / 'metrics'}")
    print(f"  figures:     {run / 'figures'}\n  test:        {run / 'eval' / 'summary.json'}")
    print(f"  capture rate over {summary['episodes']} test episodes: "
          f"{summary['capture_rate']:.1%} (escape {summary['escape_rate']:.1%}); "
          f"first capture in training: episode {summary['first_capture_episode_training']}")
    print(f"  training: {train_summary['frames_per_s']:.0f} frames/s, "
          f"{train_summary['updates_per_s']:.1f} update rounds/s; collection "
          f"{train_summary['collect_s']:.0f} s, updates {train_summary['update_s']:.0f} s, "
          f"other {train_summary['other_s']:.0f} s ({train_summary['other_share']:.1%})")
    for line in panel_report(summary.get("panel", {}), e.scripted_episodes):
        print(line)
    if cfg.train.stop_capture_rate is not None:
        reached = train_summary["time_to_capture_rate_s"]
        print(f"  capture rate {cfg.train.stop_capture_rate:.0%} in training: "
              + (f"reached after {reached:.0f} s" if reached is not None else "not reached"))
    return summary


def panel_report(panels: dict, episodes: int) -> list[str]:
    """The printed panel of ``eval/panel.json``: a heading per checkpoint and mode
    (``final``, ``final_mean``, ``best``, ``best_mean``), a line per cell."""
    from rcmac.evaluation.panel import panel_rows

    lines = []
    for which, results in panels.items():
        name, _, mean = which.partition("_")
        lines.append(f"  against the scripted panel ({name}.pt{', mean actions' if mean else ''}"
                     f", {episodes} games per cell, 95% Wilson intervals):")
        lines += [f"    {row}" for row in panel_rows(results)]
    return lines


def final_panel(cfg: DictConfig, trainer, run: Path) -> dict:
    """The fixed-opponent panel for the final policies and, if the run kept one, for
    ``checkpoints/best.pt`` (each group at its best panel score during training);
    ``eval/panel.json``."""
    from rcmac.evaluation.loading import load_algorithms
    from rcmac.evaluation.panel import play_panel

    e = cfg.eval
    kw = dict(episodes=int(e.scripted_episodes), seed=int(e.seed), device=str(cfg.device),
              deterministic=bool(e.deterministic))
    mean = (None if e.get("panel_mean_jitter") is None else
            {**kw, "deterministic": True, "jitters": [float(e.panel_mean_jitter)]})
    out = {"final": play_panel(cfg.env, cfg.scenario, trainer.algos, **kw)}
    if mean:
        out["final_mean"] = play_panel(cfg.env, cfg.scenario, trainer.algos, **mean)
    best = run / "checkpoints" / "best.pt"
    if best.exists():
        _, algos, state = load_algorithms(best, str(cfg.device))
        out["best"] = play_panel(cfg.env, cfg.scenario, algos, **kw)
        if mean:
            out["best_mean"] = play_panel(cfg.env, cfg.scenario, algos, **mean)
        # each group's own best moment (a best.pt from before that: one moment for both)
        out["best"]["at"] = {g: {k: at[k] for k in ("frames", "episodes")}
                             for g, at in state.get("at", {g: state["counters"]
                                                           for g in algos}).items()}
    (run / "eval").mkdir(parents=True, exist_ok=True)
    (run / "eval" / "panel.json").write_text(json.dumps(out, indent=2))
    return out


class Stopped(BaseException):  # (like KeyboardInterrupt: no "except Exception" swallows it)
    """SIGTERM or SIGINT outside the training loop (which checkpoints them itself)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


def _stop_outside_training() -> None:
    """SIGTERM/SIGINT raise :class:`Stopped` (the trainer puts its own handler in place
    while it trains, and this one back after)."""
    def handler(signum, frame):
        raise Stopped(signum)

    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            signal.signal(sig, handler)
        except ValueError:  # not the main thread
            return


def _run_dir(cfg: DictConfig) -> Path:
    if cfg.get("resume"):
        p = Path(cfg.resume)
        return p if p.is_dir() else run_dir_of(p)
    return Path(cfg.run_dir)


def _fail(message: str, code: int) -> None:
    print(f"rcmac-train: {message}", file=sys.stderr)
    sys.exit(code)


def _multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:
        return False


def _drop_empty_hydra_dir() -> None:
    """Remove the output folder Hydra made for this job if only Hydra's files are in it."""
    import shutil

    try:
        from hydra.core.hydra_config import HydraConfig

        out = Path(HydraConfig.get().runtime.output_dir)
    except (ValueError, AttributeError):
        return
    from rcmac.training.rundir import LOCK_NAME, held_elsewhere

    if held_elsewhere(out):  # another run's folder (this one was refused): never touched
        return
    if out.is_dir() and {p.name for p in out.iterdir()} <= {".hydra", "cli.log", LOCK_NAME,
                                                            f"{HydraConfig.get().job.name}.log"}:
        shutil.rmtree(out, ignore_errors=True)


@hydra.main(config_path=CONF_DIR, config_name="config", version_base="1.3")
def train(cfg: DictConfig) -> float:
    """``rcmac-train``; returns the test capture rate (the objective of sweeps).

    A bad config value exits with status 2 and one line naming it (nothing is left behind);
    SIGTERM/SIGINT write a checkpoint and exit with 128 + the signal; NaN/inf in training
    exits with status 1, keeping the last good checkpoint.
    """
    from rcmac.training.config import ConfigError
    from rcmac.training.trainer import TrainingDiverged, TrainingInterrupted

    if _multirun():  # a sweep's launcher reports each job's error itself
        return float(run_training(cfg)["capture_rate"])
    _stop_outside_training()
    try:
        return float(run_training(cfg)["capture_rate"])
    except Stopped as err:  # a signal outside the training loop (the test episodes, ...)
        run = _run_dir(cfg)
        keep = ((run / "checkpoints" / "latest.pt").exists() and
                f"; the checkpoints are intact\n  continue with: rcmac-train resume={run} "
                "(it plays the test episodes again)")
        partial = getattr(err, "partial", None)  # the test games that had ended
        if partial:
            print(f"rcmac-train: the {partial[1]} of {partial[2]} test games that had ended "
                  f"are in {partial[0]} (marked partial)", file=sys.stderr)
        _fail(f"stopped by {signal.Signals(err.signum).name} outside the training loop"
              + (keep or "; nothing was trained yet"), 128 + err.signum)
    except (ConfigError, CheckpointError) as err:
        _drop_empty_hydra_dir()
        _fail(str(err), 2)
    except TrainingInterrupted as err:
        run = err.checkpoint.parent.parent
        _fail(f"{err}\n  continue with: rcmac-train resume={run}", 128 + err.signum)
    except TrainingDiverged as err:
        _fail(str(err), 1)
    except OSError as err:
        if err.filename is None:
            raise
        # an unreadable or read-only folder, a full disk: the path and the cause
        _fail(f"{err.filename}: {err.strerror or err}; check the folder's permissions and "
              "free space", 2)
    finally:
        if cfg.get("resume"):
            _drop_empty_hydra_dir()  # the resumed run writes into its own folder


def check_video(video_format: str, trajectories: int) -> None:
    """``rcmac-eval video=true`` can run: a known format, games recorded, imageio and plotly."""
    import importlib.util

    if video_format not in ("gif", "mp4"):
        raise ValueError(f"video_format={video_format!r}: gif or mp4")
    if trajectories < 1:
        raise ValueError("video=true needs trajectories >= 1 (the games drawn)")
    missing = [m for m in ("imageio", "plotly") + (("imageio_ffmpeg",) if video_format == "mp4"
                                                   else ()) if importlib.util.find_spec(m) is None]
    if missing:
        raise ValueError(f"video=true needs {', '.join(missing)}: pip install 'rcmac[video]'")


@hydra.main(config_path=CONF_DIR, config_name="eval", version_base="1.3")
def evaluate(cfg: DictConfig) -> float:
    """``rcmac-eval checkpoint=PATH episodes=500 [evader=potential]``."""
    from omegaconf import OmegaConf

    from rcmac.evaluation.evaluate import evaluate_checkpoint

    def fail(message: str) -> None:
        print(f"rcmac-eval: {message}", file=sys.stderr)
        sys.exit(2)

    from omegaconf.errors import MissingMandatoryValue

    try:  # the values (and the device) before the checkpoint is read
        OmegaConf.to_object(cfg)
    except MissingMandatoryValue:
        fail("checkpoint: missing; rcmac-eval checkpoint=RUN_DIR_OR_FILE")
    except ValueError as err:
        fail(str(err).splitlines()[0])
    try:
        if cfg.video:
            check_video(cfg.video_format, cfg.trajectories)
        summary = evaluate_checkpoint(
            cfg.checkpoint, episodes=cfg.episodes, out_dir=cfg.out_dir, device=cfg.device,
            deterministic=cfg.deterministic, hunters=cfg.hunters, evader=cfg.evader,
            trajectories=cfg.trajectories, seed=cfg.seed, start_jitter=cfg.start_jitter)
    except (CheckpointError, ValueError) as err:
        fail(str(err).splitlines()[0])
    except OSError as err:  # an unreadable or read-only folder
        where = err.filename or cfg.checkpoint
        fail(f"{where}: {err.strerror or err}; check its permissions, or write elsewhere "
             "with out_dir=...")
    except (KeyError, RuntimeError) as err:  # weights or groups that do not fit the config
        fail(f"{cfg.checkpoint}: does not fit the config stored in it ({type(err).__name__}: "
             f"{str(err).splitlines()[0][:300]})")
    if cfg.video:
        from rcmac.evaluation.render import render_games

        out = Path(summary["out_dir"])
        media = render_games(out, cfg.video_format)
        saved = json.loads((out / "summary.json").read_text())
        (out / "summary.json").write_text(json.dumps({**saved, **media}, indent=2))
        print(f"video: {media['video']}\nviewer: {media['viewer']}")
    if cfg.deterministic and not summary["start_jitter"]:
        print("rcmac-eval: deterministic=true at the fixed start: the players' mean actions "
              "make every game the same game; set start_jitter (e.g. 10) for games that "
              "differ", file=sys.stderr)
    print(json.dumps({k: summary[k] for k in ("episodes", "capture_rate", "escape_rate",
                                              "collision_rate", "timeout_rate",
                                              "mean_steps_to_capture")}, indent=2))
    return float(summary["capture_rate"])
