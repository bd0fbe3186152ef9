"""Dataclass schemas of the training job's config, registered in Hydra's ConfigStore.

``conf/config.yaml`` starts from :class:`Config` (stored as ``config_schema``), so a
mistyped or unknown key anywhere fails with Hydra's message before anything runs.
The per-group algorithm configs are validated against each algorithm's own
schema when the algorithm is built (:func:`rcmac.algorithms.parse_algo_config`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore

from rcmac.envs.config import EnvConfig, ScenarioConfig
from rcmac.envs.groups import GROUPS
from rcmac.envs.params import check_finite, nonfinite


@dataclass
class PlayConfig:
    """Who plays a group's side in each training game (docs/training.md#opponents): shares
    of the group's current policy, of its past snapshots, and of scripted players (drawn
    per game at its start; normalised)."""

    current: float = 1.0
    pool: float = 0.0  # uniform over the group's snapshots (train.snapshot_every_*)
    scripted: dict[str, float] = field(default_factory=dict)  # e.g. {straight: 0.2}
    # prioritized opponents: the scripted share goes to each scripted player in proportion
    # to its configured share x (its win rate over its last `window` games)^prioritize; so
    # the players the learners lose to play more often (0: the configured shares throughout)
    prioritize: float = 0.0
    window: int = 100

    def __post_init__(self):
        shares = {"current": self.current, "pool": self.pool, **self.scripted}
        for k, v in shares.items():
            if not (isinstance(v, (int, float)) and v >= 0 and v < float("inf")):
                raise ValueError(f"{k}={v}: a share must be a finite number >= 0")
        if sum(shares.values()) <= 0:
            raise ValueError("the shares are all 0: give current, pool or scripted a share")
        if not (isinstance(self.prioritize, (int, float)) and 0 <= self.prioritize < 100):
            raise ValueError(f"prioritize={self.prioritize}: an exponent >= 0 (0 = off; 1 or 2 "
                             "is usual)")
        if not (isinstance(self.window, int) and self.window >= 1):
            raise ValueError(f"window={self.window}: a number of games >= 1")


@dataclass
class JumpStartConfig:
    """A scripted guide plays the first steps of each game of a group (docs/training.md#opponents):
    each game's guided horizon is uniform in ``[0, H]``, with ``H`` falling linearly from
    ``steps`` at the start to 0 at ``until`` (a share of the budget)."""

    policy: str = "intercept"
    steps: int = 300
    until: float = 0.5

    def __post_init__(self):
        if self.steps < 0:
            raise ValueError(f"steps={self.steps}: must be >= 0")
        if not 0 < self.until <= 1:
            raise ValueError(f"until={self.until}: a share of the budget in (0, 1]")


def _opponent_names(against) -> list[str] | None:
    """``against`` of ``train.imitate`` and ``train.self_imitate``: None, or a list of the
    other group's member names."""
    if against is None:
        return None
    if isinstance(against, str) or not all(isinstance(n, str) for n in against):
        raise ValueError(f"against={against!r}: a list of opponent names, e.g. [evasive]")
    return list(against)


@dataclass
class ImitateConfig:
    """A group's actor also imitates a scripted guide (docs/training.md#imitation): the guide
    labels every state the group meets in training with its own action, the replay keeps the
    label, and the actor's loss gets ``w * sum_d (a_d - a_guide_d)^2`` on its deterministic
    action, with ``w`` falling linearly from ``weight`` to ``floor`` at ``until`` (a share of
    the budget) and staying there: with ``floor`` 0 (the default) the group then learns from
    its reward alone, with ``floor > 0`` the guide keeps pulling at the actor to the end.
    ``against``: the other group's members in its ``train.play`` mixture (``current``,
    ``pool`` or a scripted player's name) whose games alone are labelled and pulled at; the
    term is then the mean over those states. None (the default): every game."""

    policy: str = "intercept"
    weight: float = 1.0
    until: float = 0.5
    floor: float = 0.0
    against: list[str] | None = None

    def __post_init__(self):
        self.against = _opponent_names(self.against)
        if not (math.isfinite(self.weight) and self.weight >= 0):
            raise ValueError(f"weight={self.weight}: must be a finite number >= 0")
        if not (math.isfinite(self.floor) and 0 <= self.floor <= self.weight):
            raise ValueError(f"floor={self.floor}: must be a finite number in [0, weight="
                             f"{self.weight}] (the weight falls from weight to floor)")
        if not 0 < self.until <= 1:
            raise ValueError(f"until={self.until}: a share of the budget in (0, 1]")


@dataclass
class SelfImitateConfig:
    """A group's actor also imitates its own play in the games it won (self-imitation
    learning, Oh et al. 2018; docs/training.md#self-imitation): each won game's
    observations and played actions go into a memory of the newest ``size`` such steps,
    and every update adds ``weight * mean sum_d (a_d - a_played_d)^2`` on a minibatch drawn
    from it (``a`` the action ``train.imitate`` pulls, the actor's mean by default).
    ``against``: only the games against these members of the other group's ``train.play``
    mixture (``current``, ``pool`` or a scripted player's name); None: every game.
    ``min_games``: the pull begins once the memory holds this many won games (a pull
    towards one or two games' actions can pull the actor away from what it plays in the
    others)."""

    weight: float = 1.0
    size: int = 50_000
    against: list[str] | None = None
    min_games: int = 1  # the pull begins once this many won games are kept

    def __post_init__(self):
        if not (isinstance(self.min_games, int) and self.min_games >= 1):
            raise ValueError(f"min_games={self.min_games}: an integer >= 1, the won games "
                             "kept before the pull begins")
        self.against = _opponent_names(self.against)
        if not (math.isfinite(self.weight) and self.weight > 0):
            raise ValueError(f"weight={self.weight}: must be a finite number > 0")
        if not (isinstance(self.size, int) and self.size >= 1):
            raise ValueError(f"size={self.size}: the memory's steps, an integer >= 1")


@dataclass
class AnchorConfig:
    """A group's actor is pulled towards its own best policy so far (docs/training.md#anchor):
    the policy the fixed-opponent panel kept in ``checkpoints/best.pt``. Each update adds
    ``weight * sum_d (a_d - a_best_d)^2`` to the actor's loss, ``a`` its deterministic action
    and ``a_best`` that of the kept policy at the minibatch's states; the anchor moves
    whenever the panel keeps a new best, and there is none before the group's first panel.
    With ``margin`` set, the pull is on only while the group's latest panel score is more
    than ``margin`` below its best (it pulls back after a fall and lets go once the panel
    has recovered); null: always on. With ``hold`` the first fall switches it on for the
    rest of training (it still follows each new best).
    It needs the panel during training (``train.panel_every_min`` or
    ``train.panel_every_batches``)."""

    weight: float = 1.0
    margin: float | None = None
    hold: bool = False

    def __post_init__(self):
        if isinstance(self.weight, bool) or not isinstance(self.weight, (int, float)) or not (
                math.isfinite(self.weight) and self.weight > 0):
            raise ValueError(f"weight={self.weight!r}: must be a finite number > 0")
        if self.margin is not None and (
                isinstance(self.margin, bool) or not isinstance(self.margin, (int, float))
                or not 0 <= self.margin < 1):
            raise ValueError(f"margin={self.margin!r}: a panel score difference in [0, 1), "
                             "or null (always pull)")
        if not isinstance(self.hold, bool):
            raise ValueError(f"hold={self.hold!r}: true or false")
        if self.hold and self.margin is None:
            raise ValueError("hold=true needs a margin (without one the pull is always on)")


@dataclass
class CurriculumConfig:
    """One game parameter moved during training (docs/training.md#curriculum): it starts at
    ``start`` and moves linearly to the configured game's own value, which it reaches at
    ``until`` (a share of the budget) and keeps. Tests and the panel always play the
    configured game."""

    start: float = 0.0
    until: float = 0.5

    def __post_init__(self):
        if not math.isfinite(self.start):
            raise ValueError(f"start={self.start}: must be a finite number")
        if not 0 < self.until <= 1:
            raise ValueError(f"until={self.until}: a share of the budget in (0, 1]")


@dataclass
class AlternateConfig:
    """The teams take turns (docs/training.md#alternating): from ``start`` to ``until``
    (shares of the budget) one learning group at a time takes gradient steps, each for
    ``period`` of the budget, in the order ``order`` (null: the learning groups' own order,
    hunters first); before ``start`` and from ``until`` on every learning group does. Every
    group keeps playing and filling its replay through its rest. ``train.freeze`` and
    ``train.learn_from`` still apply: a turn whose group is outside its own window passes
    with no group learning."""

    period: float = 0.1
    start: float = 0.0
    until: float = 1.0
    order: list[str] | None = None

    def __post_init__(self):
        for name in ("period", "start", "until"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}={v!r}: must be a finite number")
        if not 0 < self.period <= 1:
            raise ValueError(f"period={self.period}: a share of the budget in (0, 1]")
        if not 0 <= self.start < self.until <= 1:
            raise ValueError(f"start={self.start}, until={self.until}: shares of the budget "
                             "with 0 <= start < until <= 1")
        if self.order is not None:
            self.order = [str(g) for g in self.order]
            if len(self.order) < 2 or len(set(self.order)) != len(self.order):
                raise ValueError(f"order={self.order}: two or more distinct groups, or null")

    def turn(self, used: float, groups: list[str]) -> str | None:
        """Whose turn it is once ``used`` of the budget is spent (None: outside the window,
        every group learns)."""
        if not self.start <= used < self.until:
            return None
        order = self.order or groups
        return order[int((used - self.start) / self.period) % len(order)]


@dataclass
class LrDecayConfig:
    """A group's learning rates fall over the budget (docs/training.md#lr-decay): every
    optimiser of the group (actor, critics, competitor model, alpha) keeps its configured
    rate up to ``start`` (a share of the budget) and then falls linearly to ``to`` times
    that rate at the end of the budget."""

    start: float = 0.5
    to: float = 0.1

    def __post_init__(self):
        for name in ("start", "to"):
            if isinstance(getattr(self, name), bool) or not isinstance(getattr(self, name),
                                                                        (int, float)):
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a number")
        if not 0 <= self.start < 1:
            raise ValueError(f"start={self.start}: a share of the budget in [0, 1)")
        if not (math.isfinite(self.to) and 0 <= self.to <= 1):
            raise ValueError(f"to={self.to}: the final share of the learning rate, in [0, 1]")

    def factor(self, used: float) -> float:
        """The learning rate's multiplier once ``used`` of the budget is spent."""
        fall = min(1.0, max(0.0, (used - self.start) / (1.0 - self.start)))
        return 1.0 + (self.to - 1.0) * fall


def _from_mapping(cls, value, where: str):
    """A ``cls`` dataclass from a mapping (what ``+train.play.evader={...}`` gives), with
    unknown keys and bad values named after ``where``."""
    if isinstance(value, cls):
        return value
    names = [f.name for f in dataclasses.fields(cls)]
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}={value!r}: a mapping {{{', '.join(names)}}}")
    unknown = sorted(set(value) - set(names))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(names)}")
    try:
        return cls(**{k: (dict(v) if isinstance(v, Mapping) else v) for k, v in value.items()})
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: {err}") from err


def jump_start_config(value, where: str) -> JumpStartConfig:
    return _from_mapping(JumpStartConfig, value, where)


def imitate_config(value, where: str) -> ImitateConfig:
    return _from_mapping(ImitateConfig, value, where)


def self_imitate_config(value, where: str) -> SelfImitateConfig:
    return _from_mapping(SelfImitateConfig, value, where)


def lr_decay_config(value, where: str) -> LrDecayConfig:
    return _from_mapping(LrDecayConfig, value, where)


def anchor_config(value, where: str) -> AnchorConfig:
    return _from_mapping(AnchorConfig, value, where)


def alternate_config(value, where: str) -> AlternateConfig:
    return _from_mapping(AlternateConfig, value, where)


def curriculum_config(value, where: str) -> CurriculumConfig:
    return _from_mapping(CurriculumConfig, value, where)


def play_config(value, where: str) -> PlayConfig:
    return _from_mapping(PlayConfig, value, where)


@dataclass
class TrainConfig:
    """How long and how hard to train (both groups at once)."""

    episodes: int = 2000  # stop after this many finished training episodes
    max_frames: int | None = None  # or after this many env frames (games x steps)
    max_minutes: float | None = None  # or after this much wall time
    steps_per_batch: int = 8  # env steps per collected batch (x num_envs frames)
    updates_per_batch: int = 8  # gradient updates per group per collected batch
    batch_size: int = 256  # minibatch (paper Table 1)
    buffer_size: int = 100_000  # transitions per group (the paper prints 1024)
    warmup_frames: int = 2048  # transitions in the buffer before the first update
    checkpoint_every_min: float | None = 2.0  # checkpoints/ckpt_<batch>.pt on this interval
    checkpoint_every_batches: int | None = None  # ... or every this many collected batches
    keep_checkpoints: int = 3  # the newest K interval checkpoints are kept
    checkpoint_buffers: bool = True  # replay contents in checkpoints (exact resume)
    log_every_batches: int = 10
    progress: bool = True
    num_threads: int | None = None  # torch intra-op threads (None: torch's default)
    # stop once the capture rate of the last capture_window training episodes reaches this
    # (null: never); the time it took is train_summary.json's time_to_capture_rate_s
    stop_capture_rate: float | None = None
    capture_window: int = 200  # episodes in that rate (counted from capture_window // 4 on)
    # --- opponents and schedules (docs/training.md#opponents)
    # per group: {current, pool, scripted: {name: share}} (PlayConfig); default: current only
    play: dict[str, Any] = field(default_factory=dict)
    snapshot_every_min: float | None = None  # policy snapshots (snapshots/, the pool)
    snapshot_every_batches: int | None = None  # ... or every this many batches
    pool_size: int = 10  # the newest snapshots a group's pool draws from
    group_updates: dict[str, int] = field(default_factory=dict)  # per group updates per batch
    freeze: dict[str, float] = field(default_factory=dict)  # stop a group at this budget share
    learn_from: dict[str, float] = field(default_factory=dict)  # start a group at this share
    # {period, start, until, order} (AlternateConfig): the teams take turns learning
    alternate: dict[str, Any] = field(default_factory=dict)
    # per group: {policy, steps, until} (JumpStartConfig): a scripted guide's first steps
    jump_start: dict[str, Any] = field(default_factory=dict)
    # per group: {policy, weight, until} (ImitateConfig): the actor imitates a scripted guide
    imitate: dict[str, Any] = field(default_factory=dict)
    # a group imitates its own play in the games it won, e.g.
    # {hunters: {weight: 1, against: [evasive]}} (docs/training.md#self-imitation)
    self_imitate: dict[str, Any] = field(default_factory=dict)
    # per group: {start, to} (LrDecayConfig): the group's learning rates fall over the budget
    lr_decay: dict[str, Any] = field(default_factory=dict)
    # per group: {weight, margin, hold} (AnchorConfig): the actor pulled towards its best
    # policy by the panel
    anchor: dict[str, Any] = field(default_factory=dict)
    # per game parameter: {start, until} (CurriculumConfig), e.g.
    # {capture_contact_radius: {start: 5, until: 0.5}}; keys: AUVHuntEnv.STAGE_KEYS
    curriculum: dict[str, Any] = field(default_factory=dict)
    # --- fixed-opponent panel during training (metrics/panel.jsonl, checkpoints/best.pt)
    panel_every_min: float | None = None
    panel_every_batches: int | None = None  # ... or every this many collected batches
    panel_episodes: int = 50  # games per scripted opponent and start
    panel_jitters: list[float] = field(default_factory=lambda: [0.0, 10.0])
    # with a panel during training, one more after the last batch (outside the budget), so
    # that best.pt is chosen among every policy up to the final one
    panel_at_end: bool = True

    def __post_init__(self):
        check_finite(self, "train.")  # (null, not inf, means "no limit")
        if self.stop_capture_rate is not None and not 0 < self.stop_capture_rate <= 1:
            raise ValueError(f"train.stop_capture_rate={self.stop_capture_rate}: must be in "
                             "(0, 1], or null")
        for name in ("episodes", "steps_per_batch", "batch_size", "buffer_size",
                     "log_every_batches", "keep_checkpoints", "capture_window"):
            if getattr(self, name) < 1:
                raise ValueError(f"train.{name}={getattr(self, name)}: must be >= 1")
        # new mappings, so the config these came from (a DictConfig's nodes) is left as it was
        self.play = {g: play_config(p, f"train.play.{g}") for g, p in self.play.items()}
        self.jump_start = {g: jump_start_config(j, f"train.jump_start.{g}")
                           for g, j in self.jump_start.items()}
        self.imitate = {g: imitate_config(i, f"train.imitate.{g}")
                        for g, i in self.imitate.items()}
        self.lr_decay = {g: lr_decay_config(d, f"train.lr_decay.{g}")
                         for g, d in self.lr_decay.items()}
        self.anchor = {g: anchor_config(a, f"train.anchor.{g}") for g, a in self.anchor.items()}
        if self.anchor and not (self.panel_every_min or self.panel_every_batches):
            raise ValueError(f"train.anchor: {sorted(self.anchor)} pulled towards the panel's "
                             "best policy, but there is no panel during training; set "
                             "train.panel_every_min or train.panel_every_batches")
        from rcmac.envs.auv_hunt import AUVHuntEnv

        for k in self.curriculum:
            if k not in AUVHuntEnv.STAGE_KEYS:
                raise ValueError(f"train.curriculum.{k}: not a parameter a curriculum can move;"
                                 f" choose from {', '.join(AUVHuntEnv.STAGE_KEYS)}")
        self.curriculum = {k: curriculum_config(v, f"train.curriculum.{k}")
                           for k, v in self.curriculum.items()}
        for g, f in self.freeze.items():
            if not 0 <= f <= 1:
                raise ValueError(f"train.freeze.{g}={f}: a share of the budget in [0, 1]")
        for g, f in self.learn_from.items():
            if not 0 <= f < 1:
                raise ValueError(f"train.learn_from.{g}={f}: a share of the budget in [0, 1)")
            if g in self.freeze and self.freeze[g] <= f:
                raise ValueError(f"train.learn_from.{g}={f} >= train.freeze.{g}="
                                 f"{self.freeze[g]}: the group would never learn")
        if self.alternate:
            self.alternate = alternate_config(self.alternate, "train.alternate")
        for g, n in self.group_updates.items():
            if n < 0:
                raise ValueError(f"train.group_updates.{g}={n}: must be >= 0")
        if self.pool_size < 1 or self.panel_episodes < 1:
            raise ValueError("train.pool_size and train.panel_episodes must be >= 1")
        for name in ("max_frames", "checkpoint_every_batches", "num_threads",
                     "snapshot_every_batches", "panel_every_batches"):
            v = getattr(self, name)
            if v is not None and v < 1:
                raise ValueError(f"train.{name}={v}: must be >= 1, or null")
        for name in ("max_minutes", "checkpoint_every_min", "snapshot_every_min",
                     "panel_every_min"):
            v = getattr(self, name)
            if v is not None and v <= 0:
                raise ValueError(f"train.{name}={v}: must be > 0, or null")
        if self.warmup_frames < 0:
            raise ValueError(f"train.warmup_frames={self.warmup_frames}: must be >= 0")
        if self.updates_per_batch < 0:
            raise ValueError(f"train.updates_per_batch={self.updates_per_batch}: must be >= 0")
        if self.warmup_frames > self.buffer_size:
            raise ValueError(
                f"train.warmup_frames={self.warmup_frames} > train.buffer_size={self.buffer_size}:"
                " the buffer would never fill enough to start learning; lower warmup_frames")


@dataclass
class EvalConfig:
    """The test episodes after training, and ``rcmac-eval``."""

    episodes: int = 500
    # sample from the policies, as in training: with deterministic policies every game from
    # the scenario's fixed start is the same game, and 500 test episodes would be one
    deterministic: bool = False
    hunters: str | None = None  # replace the hunters by a scripted policy: pursuit | intercept
    evader: str | None = None  # replace the evader by a scripted policy: straight | potential
    trajectories: int = 4  # games drawn in figures/trajectories.png
    seed: int = 12345
    # also play each learned group against every scripted opponent (eval_vs_scripted/)
    scripted_opponents: bool = False
    scripted_episodes: int = 200
    # the fixed-opponent panel (eval/panel.json; docs/training.md#the-panel): every learned
    # group against every scripted opponent at the fixed start and at 10 m jitter,
    # scripted_episodes games per cell, for final.pt and best.pt
    panel: bool = False
    # ... and again with the policies' mean actions at this start jitter (m), as the
    # scripted baselines are measured (docs/baselines.md: deterministic players, games that
    # differ by the start jitter alone); eval/panel.json's final_mean and best_mean
    panel_mean_jitter: float | None = None
    # start jitter of the test games (m); null: the scenario's own (which training uses)
    start_jitter: float | None = None

    def __post_init__(self):
        for name in ("episodes", "scripted_episodes", "trajectories"):
            if getattr(self, name) < (0 if name == "trajectories" else 1):
                raise ValueError(f"eval.{name}={getattr(self, name)}: must be >= "
                                 f"{0 if name == 'trajectories' else 1}")
        j = self.panel_mean_jitter
        if j is not None and not (math.isfinite(j) and j > 0):
            raise ValueError(f"eval.panel_mean_jitter={j}: must be > 0 m (with mean actions "
                             "every game from one start is the same game), or null: no "
                             "mean-action panel")
        check_eval_choices(self, "eval.")


def check_eval_choices(cfg, prefix: str) -> None:
    """The scripted players named by ``cfg.hunters`` / ``cfg.evader`` exist and the seed is a
    valid one: checked before training, not after it."""
    from rcmac.policies import EVADER_POLICIES, HUNTER_POLICIES

    for name, table in (("hunters", HUNTER_POLICIES), ("evader", EVADER_POLICIES)):
        v = getattr(cfg, name)
        if v is not None and v not in table:
            raise ValueError(f"{prefix}{name}={v!r}: the scripted {name} are "
                             f"{', '.join(sorted(table))} (or null: the learned ones)")
    if cfg.seed < 0:
        raise ValueError(f"{prefix}seed={cfg.seed}: must be >= 0")
    if cfg.seed >= 2**63:
        raise ValueError(f"{prefix}seed={cfg.seed}: must be < 2**63")


@dataclass
class LoggerConfig:
    """CSV always; wandb when ``backend: wandb`` (offline unless ``mode: online``);
    TensorBoard (torchrl's ``TensorboardLogger``, into ``RUN/tensorboard``) when
    ``backend: tensorboard``."""

    backend: str = "csv"
    project: str = "rcmac"
    entity: str | None = None
    mode: str = "offline"
    run_name: str | None = None
    tags: list[str] = field(default_factory=list)
    group: str | None = None  # wandb group (null: a sweep's runs share the sweep folder's name)
    job_type: str = "train"
    init_timeout_s: float = 30.0  # give up on wandb (and log CSV only) after this long

    def __post_init__(self):
        check_finite(self, "logger.")
        import importlib.util

        if self.init_timeout_s <= 0:
            raise ValueError(f"logger.init_timeout_s={self.init_timeout_s}: must be > 0")
        if self.backend not in ("csv", "wandb", "tensorboard"):
            raise ValueError(f"logger.backend={self.backend!r}: csv, wandb or tensorboard")
        if self.backend != "csv" and importlib.util.find_spec(self.backend) is None:
            raise ValueError(f"logger.backend={self.backend}: {self.backend} is not installed "
                             f"(pip install 'rcmac[{self.backend}]')")
        if self.mode not in ("offline", "online", "disabled"):
            raise ValueError(f"logger.mode={self.mode!r}: offline, online or disabled")


@dataclass
class Config:
    """The whole job: ``rcmac-train`` composes it from ``conf/``."""

    seed: int = 0
    device: str = "cpu"
    run_dir: str = "."
    resume: str | None = None  # a run folder (or checkpoint) to continue: rcmac-train resume=DIR
    env: EnvConfig = field(default_factory=EnvConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    algo: dict[str, Any] = field(default_factory=dict)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


@dataclass
class EvalJobConfig:
    """``rcmac-eval checkpoint=PATH episodes=500``."""

    checkpoint: str = "???"
    episodes: int = 500
    deterministic: bool = False
    hunters: str | None = None
    evader: str | None = None
    trajectories: int = 4
    seed: int = 12345
    out_dir: str | None = None  # default: <run>/eval next to the checkpoint's run
    device: str = "cpu"
    # start jitter of the games (m); null: the run's own test games' (its eval.start_jitter,
    # else its scenario's)
    start_jitter: float | None = None
    video: bool = False  # also an animation (video_format) and an HTML 3-D viewer of the games
    video_format: str = "gif"  # gif | mp4

    def __post_init__(self):
        from rcmac.envs.config import check_device

        if self.episodes < 1:
            raise ValueError(f"episodes={self.episodes}: must be >= 1 (test episodes)")
        if self.trajectories < 0:
            raise ValueError(f"trajectories={self.trajectories}: must be >= 0")
        j = self.start_jitter
        if j is not None and not (math.isfinite(j) and j >= 0):
            raise ValueError(f"start_jitter={j}: must be >= 0 m (0: the scenario's fixed "
                             "start), or null: the run's own test games'")
        check_eval_choices(self, "")
        check_device(self.device, "device")


class ConfigError(ValueError):
    """A config value is wrong: the message names the key, the value and what is allowed."""


def validate_config(cfg) -> None:
    """Check every group of a composed training config, before anything runs.

    Hydra has already refused unknown keys and wrong types; this runs each schema's range
    checks (the dataclasses' ``__post_init__``), builds the scenario, and validates each
    group's algorithm config against its algorithm's schema. Raises :class:`ConfigError`
    with a one-line message.
    """
    from omegaconf import OmegaConf

    from rcmac.algorithms import parse_algo_config
    from rcmac.envs.config import check_device, make_scenario

    def check(key, fn, strip=()):
        try:
            fn()
        except ConfigError:
            raise
        except (ValueError, TypeError) as err:
            msg = str(err).splitlines()[0]
            for prefix in strip:  # "reward: holding_near=..." -> "env.reward.holding_near=..."
                if msg.startswith(prefix):
                    msg = f"{key}.{msg[len(prefix):]}"
            raise ConfigError(msg if msg.startswith(key) else f"{key}: {msg}") from err

    check_finite_everywhere(cfg)
    check("env.game", lambda: OmegaConf.to_object(cfg.env.game),
          strip=("invalid game parameters: ",))
    check("env.reward", lambda: OmegaConf.to_object(cfg.env.reward), strip=("reward: ",))
    for key in ("env", "scenario", "train", "eval", "logger"):
        check(key, lambda k=key: OmegaConf.to_object(cfg[k]))
    check("scenario", lambda: make_scenario(cfg.scenario))
    check("device", lambda: check_device(cfg.device, "device"))
    if int(cfg.seed) < 0:
        raise ConfigError(f"seed={cfg.seed}: must be >= 0")
    if int(cfg.seed) >= 2**63:
        raise ConfigError(f"seed={cfg.seed}: must be < 2**63")
    algo = OmegaConf.to_container(cfg.algo, resolve=True)
    for group in GROUPS:
        if group not in algo:
            raise ConfigError(f"algo.{group} is missing: give each group an algorithm (e.g. "
                              f"algo=rcmac, or agent@algo.{group}=maddpg)")
        check(f"algo.{group}", lambda group=group: parse_algo_config(algo[group], group))


#: keys where an infinite value means something (never NaN)
INFINITE_OK = ("env.reward.detect_radius",)  # inf: the evader is always detected


def check_finite_everywhere(cfg) -> None:
    """Refuse NaN and inf in every float of every config group (plugin algorithms'
    included), naming the key: ``x > 0`` and ``x < 0`` are both false for NaN, so the range
    checks alone let it through."""
    from omegaconf import OmegaConf

    def walk(value, key):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{key}.{k}" if key else str(k))
            return
        bad = nonfinite(value)
        if bad is None or (key in INFINITE_OK and not math.isnan(bad)):
            return
        hint = " (null: no limit)" if key in ("train.max_minutes",) else ""
        raise ConfigError(f"{key}={value}: must be a finite number{hint}")

    for key in cfg:
        if key in ("run_dir", "resume"):  # (paths: never numbers)
            continue
        node = cfg[key]
        walk(OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node)
             else node, str(key))


def register_configs() -> None:
    """The schemas, and a config for every entry-point plugin algorithm: ``algo=<name>``
    (both groups) and ``agent@algo.<group>=<name>`` (one group) then work like the built-in
    ones, with the plugin's config dataclass as the schema."""
    import os

    from omegaconf import OmegaConf

    # ${rcmac.pid:} in the default run folder names: two jobs started in the same second
    # (for s in 0 1; do rcmac-train seed=$s & done) get two folders
    OmegaConf.register_new_resolver("rcmac.pid", os.getpid, replace=True)
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=Config)
    cs.store(name="eval_schema", node=EvalJobConfig)
    from rcmac.algorithms import load_plugins

    for name, cls in load_plugins().items():
        node = OmegaConf.structured(cls.config_class)
        cs.store(group="agent", name=name, node=node)
        cs.store(group="algo", name=name, node={g: node for g in GROUPS})
