"""Competitive training: both groups learn at once (paper Sec. 3.5, Algorithm 1).

Data flows one way: config -> env + one algorithm per group -> collector ->
one replay buffer per group -> each group's loss -> its optimisers. The run
folder gets ``checkpoints/``, ``metrics/``, ``figures/`` and ``eval/``.

A checkpoint (:meth:`Trainer.state`) holds everything the loop depends on, so that a
run resumed from it (``rcmac-train resume=RUN_DIR``) continues exactly as if it had
never stopped: networks with their target copies, optimiser states, alpha, the replay
buffers, the games in progress and the collector's current step, the RNG states, the
episode bookkeeping, the counters, and how many metric rows were written.
"""

from __future__ import annotations

import copy
import json
import math
import random
import signal
import time
import warnings
from dataclasses import asdict
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tqdm.auto import tqdm

from rcmac.algorithms import NonFiniteError, build_algorithms
from rcmac.checkpoint import (
    CheckpointError,
    keep_newest,
    link_or_copy,
    load_checkpoint,
    save_checkpoint,
)
from rcmac.envs.config import make_env, to_plain
from rcmac.envs.groups import GROUPS
from rcmac.evaluation.metrics import EpisodeTracker, summarize
from rcmac.policies import GuideLabel, JointPolicy, residual_of, scripted_player
from rcmac.policies.mixture import member_key
from rcmac.training.config import (
    alternate_config,
    anchor_config,
    curriculum_config,
    imitate_config,
    jump_start_config,
    lr_decay_config,
    play_config,
    self_imitate_config,
)
from rcmac.training.curriculum import curriculum_stage
from rcmac.training.logging import MetricsLogger
from rcmac.training.opponents import OpponentPool, jump_start
from rcmac.training.replay import (
    NextOtherAction,
    NStepReturn,
    buffer_state,
    group_transitions,
    load_buffer_state,
    make_buffer,
    sample_newest,
)
from rcmac.training.rundir import claim_run_dir
from rcmac.training.self_imitation import WonGames


class TrainingInterrupted(RuntimeError):
    """SIGTERM or SIGINT arrived; a checkpoint was written first (``checkpoint``)."""

    def __init__(self, signum: int, checkpoint: Path):
        self.signum, self.checkpoint = signum, checkpoint
        super().__init__(f"stopped by {signal.Signals(signum).name}; checkpoint {checkpoint}")


class TrainingDiverged(FloatingPointError):
    """A loss, gradient or parameter became NaN/inf; nothing was saved after the last good
    checkpoint (``last_checkpoint``, or None)."""

    def __init__(self, message: str, last_checkpoint: Path | None):
        self.last_checkpoint = last_checkpoint
        keep = (f"; the last good checkpoint is {last_checkpoint}" if last_checkpoint
                else "; no checkpoint had been written yet")
        super().__init__(message + keep)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def rng_state() -> dict[str, Any]:
    state = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(),
             "python": random.getstate()}
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _to(obj, device):
    """Tensors (and TensorDicts) in a loaded state moved to ``device``; containers kept."""
    if isinstance(obj, (torch.Tensor, TensorDictBase)):
        return obj.to(device)
    if isinstance(obj, dict):
        return {k: _to(v, device) for k, v in obj.items()}
    return obj


class Trainer:
    """Runs one competitive training job from a composed :class:`~rcmac.training.config.Config`.

    ``resume``: a checkpoint's state (:func:`rcmac.checkpoint.load_resumable`) to continue
    from; the run folder is then the checkpoint's own.

    Run state is owned by its parts, each with ``state_dict()`` / ``load_state_dict()``
    (the algorithms with their optimisers, the replay buffers, the next-action lags, the
    episode tracker, the trainer's own progress); a checkpoint is the list of them
    (:meth:`_parts`), plus the games, the collector's position and the RNG states, which are
    put back once the collector exists. New state goes into a part, never into
    :meth:`state` alone: ``tests/test_resume.py`` checks that a resumed run continues
    bit-identically.
    """

    def __init__(self, cfg: DictConfig | dict, run_dir: str | Path | None = None,
                 resume: dict[str, Any] | None = None):
        self.cfg = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
        c = self.cfg
        self.run_dir = Path(run_dir if run_dir is not None else c.run_dir).resolve()
        self.run_dir.mkdir(parents=True, exist_ok=True)
        # one owner per folder: refuses a folder in use, or a fresh run over another run
        self.release_run_dir = claim_run_dir(self.run_dir, fresh=resume is None, owner=self)
        if c.train.num_threads:
            torch.set_num_threads(int(c.train.num_threads))
        seed_everything(int(c.seed))
        self.device = torch.device(c.device)
        self.env = make_env(c.env, c.scenario, seed=int(c.seed), device=str(self.device))
        # a resumed run has its weights in the checkpoint: no warm-start files are read
        self.algos = build_algorithms(to_plain(c.algo), self.env, self.device,
                                      warm_start=resume is None)
        self.learning = [g for g, a in self.algos.items() if a.learns]
        self.opponents = None  # per-game opponents (train.play), see rcmac.training.opponents
        if c.train.play:
            self.opponents = OpponentPool({g: a.policy for g, a in self.algos.items()},
                                          {g: play_config(p, f"train.play.{g}") for g, p in
                                           to_plain(c.train.play).items()}, self.env,
                                          pool_size=int(c.train.pool_size), seed=int(c.seed))
        members = {g: (self.opponents.policy(g, a.policy) if self.opponents else a.policy)
                   for g, a in self.algos.items()}
        self.jump_starts = {}  # a scripted guide's first steps per game (train.jump_start)
        if c.train.jump_start:
            gen = torch.Generator(device=self.env.device)
            gen.manual_seed(int(c.seed) + 104729)
            self._jump_generator = gen
            self._jump_cfgs = {g: jump_start_config(j, f"train.jump_start.{g}")
                               for g, j in to_plain(c.train.jump_start).items()}
            for g, j in self._jump_cfgs.items():
                if g not in members:
                    raise ValueError(f"train.jump_start.{g}: no such group")
                members[g] = self.jump_starts[g] = jump_start(g, members[g], j, self.env, gen)
        # a scripted guide labels the states of an imitating group (train.imitate), as its
        # transitions go into the replay (one call per collector batch); with `against`,
        # the states of the games against the named opponents only
        self._imitate = {g: imitate_config(i, f"train.imitate.{g}")
                         for g, i in to_plain(c.train.imitate).items()}
        self._guides = {}
        self._guide_games: dict[str, tuple[str, torch.Tensor]] = {}
        for g, i in self._imitate.items():
            self._check_learner("train.imitate", g, "imitation trains a learner's actor")
            self._guides[g] = scripted_player(g, i.policy, f"train.imitate.{g}.policy",
                                              self.env).to(self.device)
            if i.against is not None:
                self._guide_games[g] = self._opponent_members(g, i.against)
        # a learner's actor pulled towards its own play in the games it won
        # (train.self_imitate): the won games' steps are kept as the games end
        self._won: dict[str, WonGames] = {}
        for g, si in to_plain(c.train.get("self_imitate") or {}).items():
            si = self_imitate_config(si, f"train.self_imitate.{g}")
            self._check_learner("train.self_imitate", g, "self-imitation trains a learner's "
                                "actor")
            if getattr(self.algos[g].cfg, "residual", None):
                raise ValueError(f"train.self_imitate.{g}: the {g} learn a residual "
                                 f"(algo.{g}.residual); self-imitation pulls a whole action")
            games = (self._opponent_members(g, si.against, "train.self_imitate")
                     if si.against is not None else None)
            spec = self.env.full_action_spec[g, "action"].shape
            self._won[g] = WonGames(
                g, self.env.num_envs, int(c.env.game.max_steps),
                tuple(self.env.observation_spec[g, "observation"].shape[-2:]),
                tuple(spec[-2:]), si.size, games, self.device, si.min_games)
            self.algos[g].self_imitation_weight = si.weight
        # a learner's actor pulled towards its own best policy by the panel (train.anchor);
        # the frozen copy that labels its minibatches exists once the panel has kept one
        self._anchor = {g: anchor_config(a, f"train.anchor.{g}")
                        for g, a in to_plain(c.train.get("anchor") or {}).items()}
        for g, a in self._anchor.items():
            self._check_learner("train.anchor", g, "the anchor pulls a learner's actor")
            self.algos[g].anchor_weight = a.weight
        self._anchors: dict[str, Any] = {}
        self._panel_latest: dict[str, float] = {}  # each group's score at the latest panel
        self._panel_batches: int | None = None  # counters["batches"] at the latest panel
        self._anchor_held: set[str] = set()  # groups whose pull has been switched on for good
        self._check_shaping_gamma()
        # the teams take turns learning (train.alternate); a run saved before the option
        # existed has no such key
        alternate = to_plain(c.train.get("alternate") or {})
        self._alternate = alternate_config(alternate, "train.alternate") if alternate else None
        if self._alternate is not None:
            unknown = [g for g in self._alternate.order or [] if g not in self.learning]
            if unknown:
                raise ValueError(f"train.alternate.order: {unknown} not learning groups; "
                                 f"the learning groups are {self.learning}")
            if len(self.learning) < 2:
                raise ValueError(f"train.alternate: only {self.learning} learns; taking "
                                 "turns needs two learning groups")
        # a group's learning rates fall over the budget (train.lr_decay)
        # (a run saved before the option existed has no such key: no decay)
        self._lr_decay = {g: lr_decay_config(d, f"train.lr_decay.{g}")
                          for g, d in to_plain(c.train.get("lr_decay") or {}).items()}
        for g in self._lr_decay:
            problem = ("no such group" if g not in self.algos else
                       f"the {g} group does not learn ({self.algos[g].name}, scripted or "
                       "frozen)" if g not in self.learning else
                       f"the {g} group has no optimiser ({self.algos[g].name})"
                       if not getattr(self.algos[g], "optimizers", None) else None)
            if problem:
                raise ValueError(f"train.lr_decay.{g}: {problem}; only a learning group's "
                                 "rates can fall")
        # a residual learner's replay holds its correction, recovered from the action played
        # and the scripted base's action at the same state, labelled in every game
        self._residual = [g for g, a in self.algos.items()
                          if g in self.learning and getattr(a.cfg, "residual", None)]
        # (an imitating residual learner's guide label is turned into the correction that
        # plays the guide's action, in _transitions: with the base as guide, a pull to r = 0)
        for g in self._residual:
            members[g] = GuideLabel(g, members[g], self.algos[g].policy.base,
                                    label="base_action")
        self.policy = JointPolicy(members)
        # a curriculum moves game parameters from their start values to the configured
        # game's own (train.curriculum); checked here, at the first stage, not mid-run
        self._curriculum = {k: curriculum_config(v, f"train.curriculum.{k}")
                            for k, v in to_plain(c.train.curriculum).items()}
        self._stage_final = self.env.stage()
        self.buffers = {
            g: make_buffer(c.train.buffer_size, c.train.batch_size, self.device)
            for g in self.learning
        }
        self.next_actions = {g: NextOtherAction(g) for g in self.learning
                             if self.algos[g].needs_next_other_action}
        n_step = {g: getattr(self.algos[g].cfg, "n_step", 1) for g in self.learning}
        self.n_steps = {g: NStepReturn(g, n_step[g], self.algos[g].cfg.gamma)
                        for g in self.learning if n_step[g] > 1}
        self.tracker = EpisodeTracker(self.env.num_envs, self.device)
        self.counters = {"frames": 0, "batches": 0, "updates": 0, "episodes": 0}
        self.elapsed = 0.0
        # wall time inside the collector, inside the updates, and the first time the rolling
        # capture rate reached train.stop_capture_rate (rcmac-train prints them at the end)
        self.timings = {"collect_s": 0.0, "update_s": 0.0}
        self.capture_reached_s: float | None = None
        # each learned group's best panel score so far, and its policy then (checkpoints/best.pt)
        self.best_panel: dict[str, dict] = {}
        self._best_states: dict[str, dict] = {}
        self._losses: dict[str, list[torch.Tensor]] = {}
        self._carrier = None  # the collector's current step, when resuming
        self._collector = None
        self.last_checkpoint: Path | None = None
        self._resume_env = None  # the games in progress, put back once the collector exists
        log_resume = None
        if resume is not None:
            self._load(resume)
            log_resume = {"rows": resume["log_rows"], "run_id": resume.get("wandb_run_id")}
        self._apply_curriculum()  # (a resumed run: the stage its budget has reached)
        self.logger = MetricsLogger(self.run_dir, c.logger, to_plain(c), resume=log_resume)
        OmegaConf.save(c, self.run_dir / "config.yaml", resolve=True)

    # -------------------------------------------------------------- checkpoints
    def _parts(self) -> dict[str, tuple]:
        """The run's stateful parts: checkpoint key -> ``(state_dict, load_state_dict)``."""
        algos = self.algos
        return {
            "algorithms": (lambda: {g: a.state_dict() for g, a in algos.items()},
                           lambda s: [a.load_state_dict(s[g]) for g, a in algos.items()]),
            "optimizers": (lambda: {g: a.optimizer_state() for g, a in algos.items()},
                           lambda s: [a.load_optimizer_state(s[g]) for g, a in algos.items()]),
            "buffers": (self._buffers_state, self._load_buffers),
            "next_actions": self._held_steps_part(self.next_actions),
            "tracker": (self.tracker.state_dict, self.tracker.load_state_dict),
            "progress": (self._progress_state, self._load_progress),
            **({"opponents": (self.opponents.state_dict, self.opponents.load_state_dict)}
               if self.opponents is not None else {}),
            **({"jump_start": (self._jump_state, self._load_jump_state)}
               if self.jump_starts else {}),
            **({"n_steps": self._held_steps_part(self.n_steps)} if self.n_steps else {}),
            **({"self_imitation": (lambda: {g: w.state_dict() for g, w in self._won.items()},
                                   lambda s: [w.load_state_dict(s[g])
                                              for g, w in self._won.items()])}
               if self._won else {}),
        }

    def _held_steps_part(self, holders: dict) -> tuple:
        """``(state_dict, load_state_dict)`` of each group's held-back steps (replay.py)."""
        return (lambda: {g: h.state_dict() for g, h in holders.items()},
                lambda s: [h.load_state_dict(_to(s[g], self.device)) for g, h in holders.items()])

    def state(self) -> dict[str, Any]:
        """Everything needed to continue this run exactly (see the module docstring)."""
        collector = self._collector
        parts = {k: save() for k, (save, _) in self._parts().items()}
        progress = parts.pop("progress")  # (kept at the top level, as checkpoints always were)
        return {
            "config": to_plain(self.cfg), **parts, **progress,
            "wandb_run_id": self.logger.run_id,
            "log_rows": self.logger.rows(),
            "rng": rng_state(),
            "env": self.env.game_state(),
            "carrier": (_collector_position(collector) if collector is not None
                        else self._carrier),
        }

    def _load(self, state: dict[str, Any]) -> None:
        path = state.get("path", "the checkpoint")
        parts = self._parts()
        try:
            for key, (_, load) in parts.items():
                load(state if key == "progress" else state[key])
            self.env.load_game_state(state["env"])  # (checks that the games fit this env)
        except CheckpointError as err:
            raise CheckpointError(f"{path}: {err}") from err
        except (KeyError, RuntimeError, ValueError) as err:
            raise CheckpointError(f"{path}: does not fit this run's config (another "
                                  f"scenario, algorithm or width?): {type(err).__name__}: "
                                  f"{err}") from err
        # put back once the collector exists (its construction resets the games)
        self._carrier = _to(state["carrier"], self.device)
        self._rng = state["rng"]
        self._resume_env = state["env"]
        self.last_checkpoint = Path(state["path"]) if "path" in state else None

    def _buffers_state(self) -> dict | None:
        if not self.cfg.train.checkpoint_buffers:
            return None
        return {g: buffer_state(b) for g, b in self.buffers.items()}  # the filled part

    def _load_buffers(self, state: dict | None) -> None:
        if state is None:
            raise CheckpointError("written with train.checkpoint_buffers=false, it holds no "
                                  "replay contents to resume from")
        for g, b in self.buffers.items():
            load_buffer_state(b, state[g], self.device)

    def _progress_state(self) -> dict[str, Any]:
        """The loop's own counters and clocks, and the losses not yet logged."""
        return {
            "counters": dict(self.counters),
            "elapsed_s": self.elapsed,
            "timings": dict(self.timings),
            "capture_reached": (None if self.capture_reached_s is None else
                                {"s": self.capture_reached_s,
                                 "rate": self.cfg.train.stop_capture_rate,
                                 "window": self.cfg.train.capture_window}),
            "pending_losses": {k: torch.stack(v) for k, v in self._losses.items()},
            "best_panel": dict(self.best_panel),
            "panel_latest": dict(self._panel_latest),
            "panel_batches": self._panel_batches,
            "anchor_held": sorted(self._anchor_held),
        }

    def _load_progress(self, state: dict[str, Any]) -> None:
        self.counters = dict(state["counters"])
        self.elapsed = float(state["elapsed_s"])
        self.timings = dict(state.get("timings", self.timings))
        # the time the *same* threshold was reached (a resume may ask for another one)
        reached = state.get("capture_reached")
        t = self.cfg.train
        self.capture_reached_s = (reached["s"] if reached and (reached["rate"], reached["window"])
                                  == (t.stop_capture_rate, t.capture_window) else None)
        self._losses = {k: list(v) for k, v in _to(state["pending_losses"], self.device).items()}
        self.best_panel = dict(state.get("best_panel", {}))
        self._panel_latest = dict(state.get("panel_latest", {}))
        self._panel_batches = state.get("panel_batches")
        self._anchor_held = set(state.get("anchor_held", ()))
        self._best_states = {}
        best = self.run_dir / "checkpoints" / "best.pt"
        if self.best_panel and best.exists():
            kept = load_checkpoint(best, map_location=self.device)
            if "score" in self.best_panel:  # a run from before each group kept its own best
                at = {k: v for k, v in self.best_panel.items() if k != "score"}
                self.best_panel = {g: {"score": kept["panel"][f"{g}_score"], **at,
                                       "panel": {k: v for k, v in kept["panel"].items()
                                                 if k.startswith(f"{g}_")}}
                                   for g in self.learning if f"{g}_score" in kept["panel"]}
            self._best_states = {g: kept["algorithms"][g] for g in self.best_panel}
        self._refresh_anchors()

    def save(self, name: str) -> Path:
        self._check_parameters()  # never write a checkpoint with NaN/inf parameters
        # latest.pt first, then its name: a run killed in between still resumes from latest.pt,
        # and a named checkpoint never exists without the latest.pt that holds the same state
        latest = save_checkpoint(self.state(), self.run_dir / "checkpoints" / "latest.pt")
        path = link_or_copy(latest, latest.with_name(f"{name}.pt"))
        self.last_checkpoint = path
        return path

    def _interval_checkpoint(self) -> None:
        ckpt_dir = self.run_dir / "checkpoints"
        self.save(f"ckpt_{self.counters['batches']:08d}")
        keep_newest(ckpt_dir, "ckpt_*.pt", int(self.cfg.train.keep_checkpoints))

    def snapshot(self) -> Path:
        """A policy-only file per learning group (``snapshots/<group>_<batch>.pt``: usable as
        ``algo.<group>.checkpoint`` and by cross-play), and into the opponents' pools."""
        self._check_parameters()
        folder = self.run_dir / "snapshots"
        b = self.counters["batches"]
        for g in self.learning:
            save_checkpoint({"config": to_plain(self.cfg), "kind": "snapshot", "group": g,
                             "algorithms": {g: self.algos[g].state_dict()},
                             "counters": dict(self.counters), "elapsed_s": self.elapsed},
                            folder / f"{g}_{b:08d}.pt")
        if self.opponents is not None:
            self.opponents.snapshot()
        return folder

    def panel(self) -> dict:
        """Play the fixed-opponent panel now (docs/training.md#the-panel); append it to
        ``metrics/panel.jsonl`` and keep in ``checkpoints/best.pt`` (policies only) each
        group whose score is its best so far (:meth:`_keep_best`). The global RNG states are
        put back afterwards: the panel changes nothing of the training that follows."""
        from rcmac.evaluation.panel import panel_score, play_panel

        c, t = self.cfg, self.cfg.train
        saved = rng_state()
        mark = time.perf_counter()
        try:
            results = play_panel(c.env, c.scenario, self.algos, episodes=int(t.panel_episodes),
                                 jitters=list(t.panel_jitters), seed=int(c.eval.seed),
                                 device=str(self.device), groups=list(self.learning))
        finally:
            set_rng_state(saved)
        score = panel_score(results)
        row = {**self.counters, "elapsed_s": self.elapsed, "score": score, **results}
        path = self.run_dir / "metrics" / "panel.jsonl"
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("a") as f:
            f.write(json.dumps(row) + "\n")
        self.logger.log_panel({**results, "score": score}, step=self.counters["frames"])
        self._panel_latest.update({g: results[f"{g}_score"] for g in self.learning
                                   if f"{g}_score" in results})
        self._panel_batches = self.counters["batches"]
        self._keep_best(results)
        self._anchor_held |= {g for g, a in self._anchor.items()
                              if a.hold and self._fallen(g, a.margin)}
        self.timings["panel_s"] = self.timings.get("panel_s", 0.0) + time.perf_counter() - mark
        return results

    def _refresh_anchors(self, groups=None) -> None:
        """Each anchored group's frozen copy (``train.anchor``) set to its best policy kept by
        the panel (only ``groups``, where given: those whose best has just changed); none for
        a group without one yet."""
        for g in self._anchor:
            if g not in self._best_states or (groups is not None and g not in groups):
                continue
            if g not in self._anchors:
                anchor = copy.deepcopy(self.algos[g])
                anchor.requires_grad_(False)
                self._anchors[g] = anchor
            self._anchors[g].load_state_dict(self._best_states[g])

    def anchor_on(self, group: str) -> bool:
        """Whether ``group``'s actor is pulled towards its best policy now (``train.anchor``):
        there is one, and with a ``margin`` its latest panel score is more than that below
        the best (or, with ``hold``, has been at some panel)."""
        cfg = self._anchor.get(group)
        if cfg is None or group not in self._anchors:
            return False
        if cfg.margin is None or group in self._anchor_held:
            return True
        return self._fallen(group, cfg.margin)

    def _fallen(self, group: str, margin: float) -> bool:
        """The group's latest panel score is more than ``margin`` below its best."""
        best = self.best_panel.get(group, {}).get("score", -math.inf)
        return self._panel_latest.get(group, best) < best - margin

    def _keep_best(self, results: dict) -> None:
        """``checkpoints/best.pt``: each learned group's policy at its own best panel score
        (the hunters' and the evader's panels are against fixed opponents, so one side's
        best moment need not be the other's); a group's panel cells, score and counters
        in the file are those of its own best moment. A group that has not begun to learn
        yet (``train.learn_from``) is not a candidate: its untrained policy's score would
        otherwise stand as its best. Equal scores are told apart by the games' lengths
        (:func:`~rcmac.evaluation.panel.panel_rank`)."""
        from rcmac.evaluation.panel import panel_rank

        used, start = self.budget_used(), self.cfg.train.learn_from
        rank = {g: panel_rank(results, g) for g in self.learning}
        improved = [g for g in self.learning
                    if used >= start.get(g, 0.0) and not math.isnan(rank[g][0])
                    and rank[g] > (self.best_panel.get(g, {}).get("score", -math.inf),
                                   self.best_panel.get(g, {}).get("tiebreak", -math.inf))]
        if not improved:
            return
        self._check_parameters()
        for g in improved:
            self._best_states[g] = {k: v.detach().clone() if torch.is_tensor(v) else v
                                    for k, v in self.algos[g].state_dict().items()}
            score, tie = rank[g]
            self.best_panel[g] = {"score": score, "tiebreak": tie, **self.counters,
                                  "elapsed_s": self.elapsed,
                                  "panel": {k: v for k, v in results.items()
                                            if k.startswith(f"{g}_")}}
        self._refresh_anchors(improved)
        panel = {k: v for g in self.best_panel for k, v in self.best_panel[g]["panel"].items()}
        save_checkpoint({"config": to_plain(self.cfg), "kind": "best",
                         "algorithms": {g: self._best_states.get(g, a.state_dict())
                                        for g, a in self.algos.items()},
                         "counters": dict(self.counters), "elapsed_s": self.elapsed,
                         "at": {g: {k: b[k] for k in (*self.counters, "elapsed_s")}
                                for g, b in self.best_panel.items()},
                         "panel": panel}, self.run_dir / "checkpoints" / "best.pt")

    def _check_parameters(self) -> None:
        for g, a in self.algos.items():
            for name, p in a.named_parameters():
                if not bool(torch.isfinite(p).all()):
                    raise TrainingDiverged(
                        f"group {g}: parameter {name} holds NaN/inf after update "
                        f"{self.counters['updates']}", self.last_checkpoint)

    # --------------------------------------------------------------------- loop
    def _done(self) -> bool:
        t = self.cfg.train
        if self.counters["episodes"] >= t.episodes:
            return True
        if t.stop_capture_rate is not None and self.capture_reached_s is not None:
            return True
        if t.max_frames is not None and self.counters["frames"] >= t.max_frames:
            return True
        return t.max_minutes is not None and self.elapsed >= 60 * t.max_minutes

    def _make_collector(self):
        from torchrl.collectors import Collector

        c, env = self.cfg, self.env
        collector = Collector(env, self.policy, frames_per_batch=env.num_envs
                              * c.train.steps_per_batch, total_frames=-1, device=self.device,
                              auto_register_policy_transforms=False)
        if self._resume_env is not None:
            # the collector's construction reset the games: put back the ones in progress,
            # the collector's current step and the RNG states, in that order
            self.env.load_game_state(self._resume_env)
            if self._carrier is not None:
                _set_collector_position(collector, self._carrier)
            set_rng_state(self._rng)
            self._resume_env = self._rng = None
        return collector

    def train(self, finish_logger: bool = True) -> dict[str, Any]:
        """Run to the budget; ``finish_logger=False`` leaves the metrics logger open, for
        the caller to log the test results into the same run (then ``logger.finish()``)."""
        c = self.cfg
        t = c.train
        timed = t.max_minutes is not None  # the bar follows whichever budget is set
        bar = tqdm(total=round(60 * t.max_minutes) if timed else t.episodes,
                   unit="s" if timed else "episode", desc="training", dynamic_ncols=True,
                   # a bar on a terminal only (None: tqdm's own check); elsewhere (SLURM,
                   # joblib, a file) one line per log interval instead, see _finish_log
                   disable=None if t.progress else True,
                   initial=round(self.elapsed) if timed else min(self.counters["episodes"],
                                                                   t.episodes))
        if self.jump_starts:
            self._schedule_jump_starts()
        self._collector = collector = self._make_collector()
        start = time.perf_counter() - self.elapsed
        last_ckpt = last_snapshot = last_panel = time.perf_counter()
        # (a run saved before the frame-based panel interval has no such key)
        panel_every_b = t.get("panel_every_batches")
        stop: list[int] = []
        handlers = _catch_signals(stop)
        try:
            if not self._done():  # (a finished run resumed with the same budget: nothing to do)
                mark = time.perf_counter()
                for batch in collector:
                    self.timings["collect_s"] += time.perf_counter() - mark
                    self._step(batch)
                    self.elapsed = time.perf_counter() - start
                    self._check_capture_rate()
                    self._update_bar(bar, timed)
                    if self.counters["batches"] % t.log_every_batches == 0 or self._done():
                        self._finish_log(bar)
                    if self._done() and not stop:  # (a signal in the last batch: stop)
                        break
                    now, n = time.perf_counter(), self.counters["batches"]
                    if _due(n, t.snapshot_every_batches, t.snapshot_every_min, now - last_snapshot):
                        self.snapshot()
                        last_snapshot = now
                    if _due(n, panel_every_b, t.panel_every_min, now - last_panel):
                        self.panel()
                        last_panel = time.perf_counter()
                    if stop or _due(n, t.checkpoint_every_batches, t.checkpoint_every_min,
                                    time.perf_counter() - last_ckpt):
                        self._interval_checkpoint()
                        last_ckpt = time.perf_counter()
                    if stop:  # SIGTERM / SIGINT: checkpointed at the batch boundary; stop
                        raise TrainingInterrupted(stop[0], self.last_checkpoint)
                    mark = time.perf_counter()
        except BaseException:
            self.logger.finish()
            raise
        finally:
            _restore_signals(handlers)
            if _collector_position(collector) is not None:  # for the final checkpoint
                self._carrier = _collector_position(collector)
            collector.shutdown()
            self._collector = None
            bar.close()
        try:
            self._panel_at_end()
            final = self.save("final")
        except BaseException:
            self.logger.finish()
            raise
        if finish_logger:
            self.logger.finish()
        summary = {**summarize(self.tracker.episodes), **self.counters,
                   "wall_time_s": self.elapsed, **self.throughput(),
                   "time_to_capture_rate_s": self.capture_reached_s,
                   "checkpoint": str(final)}
        (self.run_dir / "metrics" / "train_summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    def _panel_at_end(self) -> None:
        """The panel once more after the last batch (``train.panel_at_end``), where a panel
        runs during training and none has been played at this batch yet (a finished run
        resumed plays none again): ``best.pt`` is then chosen among every policy up to
        ``final.pt``'s, and a skill learned after the last timed panel is not lost to it."""
        t = self.cfg.train
        during = t.panel_every_min or t.get("panel_every_batches")
        if (t.get("panel_at_end", False) and during and self.learning
                and self._panel_batches != self.counters["batches"]):
            self.panel()

    def throughput(self) -> dict[str, float]:
        """Frames/s and update rounds/s over the run's wall time, and how that time split:
        inside the collector (game + acting), inside the updates (sampling included), and
        the rest (replay writes, episode bookkeeping, logging, checkpoints)."""
        wall = max(self.elapsed, 1e-9)
        collect, update = self.timings["collect_s"], self.timings["update_s"]
        return {"frames_per_s": self.counters["frames"] / wall,
                "updates_per_s": self.counters["updates"] / wall,
                "collect_s": collect, "update_s": update,
                "other_s": max(wall - collect - update, 0.0),
                "other_share": max(wall - collect - update, 0.0) / wall}

    def _check_capture_rate(self) -> None:
        t = self.cfg.train
        if t.stop_capture_rate is None or self.capture_reached_s is not None:
            return
        if not getattr(self, "_new_episodes", None):
            return
        recent = self.tracker.episodes[-t.capture_window:]
        if len(recent) < max(1, t.capture_window // 4):
            return
        if summarize(recent)["capture_rate"] >= t.stop_capture_rate:
            self.capture_reached_s = self.elapsed

    def _step(self, batch) -> None:
        c = self.cfg
        if self.jump_starts:
            self._schedule_jump_starts()  # for the games that start in the next batch
        self.counters["frames"] += batch.numel()
        self.counters["batches"] += 1
        self._apply_curriculum()  # the rules of the next batch
        episodes = self.tracker.update(batch)
        self.counters["episodes"] += len(episodes)
        self._new_episodes = episodes
        if self.opponents is not None:
            self.opponents.record(episodes)
        if episodes:
            self.logger.log_episodes([
                {**asdict(e), "frames": self.counters["frames"]} for e in episodes])
        for won in self._won.values():
            won.record(batch)
        for g in self.learning:
            stored = self._transitions(batch, g)
            if stored.shape[0]:  # (n-step returns hold the first batches' steps back)
                self.buffers[g].extend(stored)
            for k, v in self.algos[g].after_collection(self.buffers[g]).items():
                self._losses.setdefault(f"{g}/{k}", []).append(torch.as_tensor(v))
        if all(len(self.buffers[g]) >= c.train.warmup_frames for g in self.learning):
            self._schedule_imitation()
            self._schedule_lr()
            mark = time.perf_counter()
            self._updates(c.train.updates_per_batch)
            self.timings["update_s"] += time.perf_counter() - mark

    def _apply_curriculum(self) -> None:
        """Set every curriculum parameter for the budget used so far (docs/training.md#curriculum)."""
        if self._curriculum:
            self.env.set_stage(**curriculum_stage(self._curriculum, self._stage_final,
                                                  self.budget_used()))

    def _jump_state(self) -> dict:
        return {"generator": self._jump_generator.get_state(),
                "horizon": {g: j.horizon.clone() for g, j in self.jump_starts.items()}}

    def _load_jump_state(self, state: dict) -> None:
        self._jump_generator.set_state(state["generator"])
        for g, j in self.jump_starts.items():
            j.horizon = state["horizon"][g].to(j.horizon.device).clone()

    def _schedule_jump_starts(self) -> None:
        """Lower each guide's horizon with the budget used (linear to 0 at ``until``)."""
        used = self.budget_used()
        for g, j in self.jump_starts.items():
            cfg = self._jump_cfgs[g]
            j.horizon_max = round(cfg.steps * max(0.0, 1.0 - used / cfg.until))

    def _schedule_imitation(self) -> None:
        """Lower each imitation weight with the budget used (linear to ``floor`` at ``until``)."""
        used = self.budget_used()
        for g, i in self._imitate.items():
            fall = max(0.0, 1.0 - used / i.until)
            self.algos[g].imitation_weight = i.floor + (i.weight - i.floor) * fall

    def _schedule_lr(self) -> None:
        """Set each decaying group's learning rates for the budget used (``train.lr_decay``):
        every parameter group at its configured rate (kept as ``initial_lr``, as torch's
        schedulers do, so it travels with the optimiser's state) times the decay factor."""
        used = self.budget_used()
        for g, d in self._lr_decay.items():
            factor = d.factor(used)
            for opt in self.algos[g].optimizers.values():
                for group in opt.param_groups:
                    group.setdefault("initial_lr", group["lr"])
                    group["lr"] = group["initial_lr"] * factor

    def lr_factor(self, group: str) -> float:
        """The share of its configured learning rate ``group`` learns at now (1 without decay)."""
        d = self._lr_decay.get(group)
        return 1.0 if d is None else d.factor(self.budget_used())

    def budget_used(self) -> float:
        """The share of the training budget used so far (the largest over the budgets set)."""
        t = self.cfg.train
        used = [self.counters["episodes"] / t.episodes]
        if t.max_frames:
            used.append(self.counters["frames"] / t.max_frames)
        if t.max_minutes:
            used.append(self.elapsed / (60 * t.max_minutes))
        return max(used)

    def _check_learner(self, option: str, group: str, why: str) -> None:
        """``option.group`` is set for a group that must learn: refuse any other, by name."""
        if group not in self.learning:
            raise ValueError(f"{option}.{group}: " + (
                f"the {group} group does not learn ({self.algos[group].name}); {why}"
                if group in self.algos else "no such group"))

    def _check_shaping_gamma(self) -> None:
        """Warn when a learning group is paid a potential-based term (docs/game.md#shaped-rewards)
        under a discount other than ``env.reward.shaping_gamma``: the shaping then no longer
        telescopes to ``-Phi(s_0)`` under that group's own discount, and can change which
        policy is best for it."""
        from rcmac.envs.rewards import POTENTIAL_TERMS

        r = self.cfg.env.reward
        terms = {"hunters": r.get("hunter_terms") or {}, "evader": r.get("evader_terms") or {}}
        for g in self.learning:
            shaped = [t for t in POTENTIAL_TERMS.get(g, ()) if terms.get(g, {}).get(t)]
            gamma = getattr(self.algos[g].cfg, "gamma", None)
            if shaped and gamma is not None and not math.isclose(gamma, r.shaping_gamma):
                warnings.warn(
                    f"algo.{g}.gamma={gamma} but env.reward.shaping_gamma={r.shaping_gamma}: "
                    f"the {g} group's potential-based terms ({', '.join(shaped)}) are "
                    "invariant only under the learner's own discount; set "
                    f"env.reward.shaping_gamma={gamma} (docs/game.md#shaped-rewards)",
                    stacklevel=3)

    def learning_now(self) -> list[str]:
        """The learning groups inside their window: started (``train.learn_from``, a first
        phase in which the other side trains alone) and not stopped yet (``train.freeze``,
        a final phase in which one side trains against the other, fixed); while the teams
        take turns (``train.alternate``), only the group whose turn it is."""
        freeze, start = self.cfg.train.freeze, self.cfg.train.learn_from
        if not freeze and not start and self._alternate is None:
            return self.learning
        used = self.budget_used()
        learning = [g for g in self.learning
                    if used >= start.get(g, 0.0) and (g not in freeze or used < freeze[g])]
        if self._alternate is not None:  # train.alternate: the teams take turns
            turn = self._alternate.turn(used, self.learning)
            if turn is not None:
                learning = [g for g in learning if g == turn]
        return learning

    def _updates(self, rounds: int) -> None:
        """``rounds`` update rounds (``train.group_updates`` per group where set): one
        gradient step of every learning group each."""
        per_group = self.cfg.train.group_updates
        learning = self.learning_now()
        rounds = max([rounds, *(per_group.get(g, rounds) for g in learning)])
        for r in range(rounds):
            for g in learning:
                if r >= per_group.get(g, self.cfg.train.updates_per_batch):
                    continue
                algo, buf = self.algos[g], self.buffers[g]
                newest = {"newest": partial(sample_newest, buf)} if algo.needs_newest else {}
                batch = buf.sample()
                if g in self._won and self._won[g].ready:  # its won games' steps
                    self._won[g].label(batch)
                if self.anchor_on(g):  # the best policy's actions (train.anchor)
                    with torch.no_grad():
                        batch.set((g, "anchor_action"),
                                  self._anchors[g].deterministic_action(batch))
                try:
                    out = algo.update(batch, **newest)
                except NonFiniteError as err:
                    raise TrainingDiverged(
                        f"group {g}, update {self.counters['updates'] + 1} "
                        f"({self.algos[g].name}): {err}", self.last_checkpoint) from err
                for k, v in out.items():
                    self._losses.setdefault(f"{g}/{k}", []).append(v)
            self.counters["updates"] += 1

    def _update_bar(self, bar, timed: bool) -> None:
        if timed:
            bar.update(max(0, min(round(self.elapsed), bar.total) - bar.n))
        else:
            n = len(getattr(self, "_new_episodes", []))
            bar.update(min(n, max(0, bar.total - bar.n)))

    def _finish_log(self, bar) -> None:
        self._check_parameters()
        row = self._log_row(self.tracker.episodes[-200:], self._losses)
        self._losses = {}
        bar.set_postfix(episodes=self.counters["episodes"], fps=f"{row['frames_per_s']:.0f}",
                        capture=f"{row['capture_rate']:.2f}",
                        escape=f"{row['escape_rate']:.2f}")
        if bar.disable and self.cfg.train.progress:  # not a terminal: one plain line
            print(f"training: {self.elapsed:.0f} s, episodes {self.counters['episodes']}, "
                  f"frames {self.counters['frames']}, {row['frames_per_s']:.0f} frames/s, "
                  f"capture {row['capture_rate']:.2f}, escape {row['escape_rate']:.2f}",
                  flush=True)

    def _opponent_members(self, g: str, names, option: str = "train.imitate"
                          ) -> tuple[str, torch.Tensor]:
        """The other group and its mixture's members named in ``<option>.<g>.against``."""
        where = f"{option}.{g}.against"
        other = next(o for o in GROUPS if o != g)
        play = self.opponents.groups.get(other) if self.opponents is not None else None
        if play is None:
            raise ValueError(f"{where}: the {other} play no mixture of opponents; give "
                             f"train.play.{other} (docs/training.md#opponents) or drop {where}")
        unknown = sorted(set(names) - set(play.names))
        if unknown or not names:
            raise ValueError(f"{where}={list(names)}: {f'unknown {unknown}; ' if unknown else ''}"
                             f"name one or more of the {other}'s members in train.play."
                             f"{other}: {', '.join(dict.fromkeys(play.names))}")
        idx = [k for k, n in enumerate(play.names) if n in names]
        return other, torch.tensor(idx, dtype=torch.long, device=self.device)

    def _guide_labels(self, batch, g: str, td) -> None:
        """The guide's action at each stored state of ``g`` into ``td`` as ``(g,
        "guide_action")``; with ``against``, ``(g, "guide_mask")`` (1 in the games against
        the named opponents, where alone the guide is asked)."""
        guide = self._guides[g]
        flat = batch.reshape(-1)
        shape = td.get((g, "action")).shape
        if g not in self._guide_games:
            label = guide(flat.select(*guide.in_keys)).get((g, "action"))
        else:
            other, idx = self._guide_games[g]
            mine = torch.isin(flat.get(member_key(other)), idx)
            label = flat.get((g, "action")).clone()  # (outside the named games: masked out)
            rows = mine.nonzero().squeeze(-1)
            if rows.numel():
                label[rows] = guide(flat[rows].select(*guide.in_keys)).get((g, "action"))
            td.set((g, "guide_mask"), mine.to(label.dtype).view(*shape[:-2], 1)
                   .expand(shape[:-1]).clone())
        td.set((g, "guide_action"), label.reshape(shape))

    def _transitions(self, batch, g: str):
        td = group_transitions(batch, g, self.algos[g].extra_keys, flatten=False)
        if g in self._imitate:
            self._guide_labels(batch, g, td)
        if g in self._residual:  # the learner's own action: the correction (docs/training.md#residual)
            base = batch.get((g, "base_action"))
            scale = self.algos[g].policy.scale
            td.set((g, "action"), residual_of(td.get((g, "action")), base, scale))
            if g in self._imitate:  # the guide's action as a correction of the base
                td.set((g, "guide_action"), residual_of(td.get((g, "guide_action")), base, scale))
        if g in self.next_actions:
            td = self.next_actions[g](td, flatten=False)
        if g in self.n_steps:
            td = self.n_steps[g](td)
        return td.reshape(-1)

    def _log_row(self, recent, losses) -> dict[str, Any]:
        s = summarize(recent) if recent else {}
        row = {
            **self.counters, "elapsed_s": self.elapsed,
            "frames_per_s": self.counters["frames"] / max(self.elapsed, 1e-9),
            "capture_rate": s.get("capture_rate", math.nan),
            "escape_rate": s.get("escape_rate", math.nan),
            "collision_rate": s.get("collision_rate", math.nan),
            "timeout_rate": s.get("timeout_rate", math.nan),
            "mean_steps": s.get("mean_steps", math.nan),
        }
        for g in GROUPS:
            row[f"{g}/episode_reward"] = s.get(f"{g}_mean_reward", math.nan)
            row[f"{g}/reward_per_step"] = s.get(f"{g}_reward_per_step", math.nan)
        row.update({k: torch.stack(list(v)).float().mean().item() for k, v in losses.items()})
        for g in self._imitate:
            row[f"{g}/imitation_weight"] = self.algos[g].imitation_weight
        for g, won in self._won.items():
            row[f"{g}/self_imitation_games"] = won.won_games
            row[f"{g}/self_imitation_steps"] = len(won)
        for g in self._anchor:
            row[f"{g}/anchor_on"] = float(self.anchor_on(g))
        for g in self._lr_decay:
            row[f"{g}/lr_factor"] = self.lr_factor(g)
        if self.opponents is not None:
            row.update(self.opponents.metrics())
        if self._curriculum:
            stage = self.env.stage()
            row.update({f"stage/{k}": stage[k] for k in self._curriculum})
        self.logger.log(row, step=self.counters["frames"])
        return row


def _collector_position(collector) -> TensorDictBase | None:
    """A copy of the collector's current step (the tensordict its next batch starts from).
    torchrl 0.15's ``Collector`` keeps it in the private ``_carrier``, and its
    ``state_dict()`` does not hold it: this accessor and the next are the only places that
    know."""
    carrier = getattr(collector, "_carrier", None)
    return None if carrier is None else carrier.clone()


def _set_collector_position(collector, carrier: TensorDictBase) -> None:
    collector._carrier = carrier.to(collector._carrier.device)


def _due(batches: int, every_batches: int | None, every_min: float | None,
         since_s: float) -> bool:
    """Whether an interval action is due: every ``every_batches`` collected batches, or
    ``every_min`` minutes after the last time (``since_s`` seconds ago); null is never."""
    return bool((every_batches and batches % every_batches == 0) or
                (every_min and since_s >= 60 * every_min))


def _catch_signals(stop: list[int]) -> dict:
    """SIGTERM/SIGINT append to ``stop`` instead of killing the run (main thread only)."""
    def handler(signum, frame):
        stop.append(signum)
        # a second signal is not held back: it stops the run at once
        signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT
                      else signal.SIG_DFL)

    saved = {}
    for sig in (signal.SIGTERM, signal.SIGINT):
        try:
            saved[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread (some launchers): keep the defaults
            break
    return saved


def _restore_signals(saved: dict) -> None:
    for sig, old in saved.items():
        signal.signal(sig, old)
