"""``rcmac-campaign SPEC``: a comparison campaign that survives interruption (docs/results.md).

A campaign is a grid of training runs (algorithm x scenario x seed) described as data in a
YAML file (``rcmac/campaigns/comparison.yaml``), each run in its own fixed folder
``OUT/<scenario>/<algorithm>/seed<k>``. Running the campaign again after a kill, a stopped
machine or a closed laptop looks at every folder first:

* a complete ``eval/summary.json``: the run is **finished** and skipped;
* ``checkpoints/latest.pt`` present: the run was **interrupted** and resumes from it
  (``rcmac-train resume=DIR``: the exact resume of a single run);
* a folder without a checkpoint (killed in its first minutes): moved aside to
  ``DIR.aborted-<n>`` and started again;
* no folder: **started**.

A finished or interrupted run whose ``config.yaml`` is not the experiment the file now
asks for (another recipe, budget or setting: :func:`differences`) is **stale**: the
campaign refuses to run until it is moved away, by hand or with ``--set-aside`` (to
``DIR.stale-<n>``, then started again), so that a changed file never pools old runs with
new ones; ``--restore`` leaves stale archived runs out.

Runs are ordered seed by seed (every algorithm's seed 0 of a scenario before any seed 1),
so a campaign cut short holds complete sets of seeds. ``--jobs N`` runs N at once, each a
``rcmac-train`` process of its own (one torch thread each on a small machine). Each run's
output goes to ``OUT/logs/``. ``--task I`` runs the I-th run alone (a SLURM array task,
docs/sweeps.md#campaigns); ``--status`` tells what is finished, running, interrupted or to
do, with the frames each run has reached.
"""

from __future__ import annotations

import argparse
import functools
import itertools
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

#: the campaign files shipped with the package (``rcmac-campaign NAME`` reads NAME.yaml)
CAMPAIGNS = Path(__file__).resolve().parent / "campaigns"


class CampaignError(ValueError):
    """A campaign file that cannot be run, with what is wrong and how to fix it."""


@dataclass(frozen=True)
class RunSpec:
    """One training run of the campaign."""

    index: int
    scenario: str
    algorithm: str
    seed: int
    overrides: tuple[str, ...]  # rcmac-train's command line, seed and folder excluded
    folder: Path

    @property
    def name(self) -> str:
        return f"{self.scenario}/{self.algorithm}/seed{self.seed}"

    def train_command(self) -> list[str]:
        return [sys.executable, "-m", "rcmac.train", *self.overrides, f"seed={self.seed}",
                f"hydra.run.dir={self.folder}"]

    def resumable_overrides(self) -> list[str]:
        """The campaign's overrides that a resume may change (``rcmac.cli.RESUMABLE``: the
        budget, evaluation and logging): what a resume takes from the file."""
        from rcmac.cli import RESUMABLE

        return [o for o in self.overrides
                if any(_key(o) == k or (k.endswith(".") and _key(o).startswith(k))
                       for k in RESUMABLE)]

    def resume_command(self) -> list[str]:
        """``rcmac-train resume=DIR`` with :meth:`resumable_overrides` (a budget changed in
        the file applies to the runs not yet finished); a resumed run keeps the rest of its
        own config."""
        keep = self.resumable_overrides()
        scratch = self.folder.parent / f".{self.folder.name}.resume"
        return [sys.executable, "-m", "rcmac.train", f"resume={self.folder}", *keep,
                f"hydra.run.dir={scratch}"]


def _key(override: str) -> str:
    return override.partition("=")[0].lstrip("+~")


@dataclass
class Campaign:
    """A campaign file, read: its runs and where they go."""

    name: str
    out: Path
    runs: list[RunSpec]
    jobs: int = 2
    tournament: dict = field(default_factory=dict)
    spec_path: Path | None = None
    compact: bool = True          # a finished run keeps its policies, not its replay
    keep_snapshots: bool = True   # ... and its policy snapshots (the same-wall-time tournament)

    def scenarios(self) -> list[str]:
        return list(dict.fromkeys(r.scenario for r in self.runs))


def _as_list(value, where: str) -> list[str]:
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(v, (str, int, float)) for v in value):
        raise CampaignError(f"{where}: a list of strings, got {value!r}")
    return [str(v) for v in value]


def load_campaign(path: str | Path, out: str | Path | None = None) -> Campaign:
    """Read a campaign file; :class:`CampaignError` naming the entry that is wrong.

    The file's keys: ``name``; ``out`` (default ``results/<name>``); ``jobs``; ``presets``
    and ``overrides`` for every run; ``algorithms`` (name -> ``overrides``, optional
    ``scenarios`` it is limited to); ``scenarios`` (name -> ``seeds``, ``presets``,
    ``overrides``, and ``algorithms``: name -> overrides of that algorithm in that scenario
    alone, last on its command line); ``tournament`` (``games``, ``start_jitter``).
    """
    path = Path(path)
    if not path.exists() and path.suffix == "" and len(path.parts) == 1:
        path = CAMPAIGNS / f"{path}.yaml"  # a name: one of the campaigns shipped with rcmac
    try:
        spec = yaml.safe_load(path.read_text())
    except OSError as err:
        raise CampaignError(f"{path}: cannot be read ({err.strerror}); give a campaign file "
                            "such as rcmac/campaigns/comparison.yaml") from err
    except yaml.YAMLError as err:
        raise CampaignError(f"{path}: not valid YAML ({str(err).splitlines()[0]})") from err
    if not isinstance(spec, dict):
        raise CampaignError(f"{path}: a mapping with name, algorithms and scenarios")
    unknown = set(spec) - {"name", "out", "jobs", "presets", "overrides", "algorithms",
                           "scenarios", "tournament", "compact", "keep_snapshots"}
    if unknown:
        raise CampaignError(f"{path}: unknown key(s) {', '.join(sorted(unknown))}")
    for key in ("name", "algorithms", "scenarios"):
        if not spec.get(key):
            raise CampaignError(f"{path}: '{key}' is missing")
    name = str(spec["name"])
    root = Path(out if out is not None else spec.get("out") or f"results/{name}")
    presets = _as_list(spec.get("presets"), f"{path}: presets")
    common = _as_list(spec.get("overrides"), f"{path}: overrides")
    algorithms, scenarios = spec["algorithms"], spec["scenarios"]
    if not isinstance(algorithms, dict) or not isinstance(scenarios, dict):
        raise CampaignError(f"{path}: algorithms and scenarios are mappings (name -> settings)")
    runs: list[RunSpec] = []
    for scen, s in scenarios.items():
        s = s or {}
        where = f"{path}: scenarios.{scen}"
        scen_keys = {"seeds", "presets", "overrides", "algorithms"}
        if set(s) - scen_keys:
            raise CampaignError(f"{where}: unknown key(s) {', '.join(sorted(set(s) - scen_keys))}")
        per_algo = s.get("algorithms") or {}
        if not isinstance(per_algo, dict) or set(per_algo) - set(algorithms):
            raise CampaignError(f"{where}.algorithms: a mapping from the campaign's algorithms "
                                f"({', '.join(algorithms)}) to their overrides in this scenario, "
                                f"got {per_algo!r}")
        per_algo = {algo: _as_list(extra, f"{where}.algorithms.{algo}")
                    for algo, extra in per_algo.items()}
        for algo in per_algo:
            only = (algorithms[algo] or {}).get("scenarios")
            if only is not None and scen not in _as_list(only, f"{path}: algorithms.{algo}"):
                raise CampaignError(f"{where}.algorithms.{algo}: {algo} does not run in {scen} "
                                    f"(algorithms.{algo}.scenarios: {only})")
        seeds = s.get("seeds")
        if not isinstance(seeds, list) or not seeds or not all(
                isinstance(k, int) and not isinstance(k, bool) for k in seeds):
            raise CampaignError(f"{where}.seeds: a list of integers, e.g. [0, 1, 2]")
        if len(set(seeds)) != len(seeds):
            raise CampaignError(f"{where}.seeds: {seeds} repeats a seed")
        scen_presets = presets + _as_list(s.get("presets"), f"{where}.presets")
        scen_over = _as_list(s.get("overrides"), f"{where}.overrides")
        for seed, (algo, a) in itertools.product(seeds, algorithms.items()):
            a = a or {}
            if set(a) - {"overrides", "scenarios"}:
                raise CampaignError(f"{path}: algorithms.{algo}: unknown key(s) "
                                    f"{', '.join(sorted(set(a) - {'overrides', 'scenarios'}))}")
            only = a.get("scenarios")
            if only is not None and scen not in _as_list(only, f"{path}: algorithms.{algo}"):
                continue
            over = []
            if scen_presets:
                over.append(f"+preset=[{','.join(scen_presets)}]")
            over += common + scen_over + _as_list(a.get("overrides"),
                                                  f"{path}: algorithms.{algo}.overrides")
            over += per_algo.get(algo, [])
            for o in over:
                if _key(o) in ("seed", "run_dir", "resume", "hydra.run.dir"):
                    raise CampaignError(f"{path}: {o!r}: the campaign sets {_key(o)} itself")
            runs.append(RunSpec(len(runs), str(scen), str(algo), seed, tuple(over),
                                root / str(scen) / str(algo) / f"seed{seed}"))
    jobs = spec.get("jobs", 2)
    if not isinstance(jobs, int) or jobs < 1:
        raise CampaignError(f"{path}: jobs={jobs!r}: a positive integer")
    tournament = spec.get("tournament") or {}
    if not isinstance(tournament, dict) or set(tournament) - {"games", "start_jitter"}:
        raise CampaignError(f"{path}: tournament: a mapping with games and start_jitter")
    flags = {k: spec.get(k, True) for k in ("compact", "keep_snapshots")}
    for k, v in flags.items():
        if not isinstance(v, bool):
            raise CampaignError(f"{path}: {k}={v!r}: true or false")
    return Campaign(name=name, out=root, runs=runs, jobs=jobs, tournament=tournament,
                    spec_path=path, **flags)


# ----------------------------------------------------------------------------- state
FINISHED, RUNNING, INTERRUPTED, ABORTED, TODO = ("finished", "running", "interrupted",
                                                 "aborted", "to do")
STALE = "stale"  # finished or interrupted, but not the experiment the file now asks for


def run_state(folder: Path) -> str:
    """What a run's folder holds: finished, running (another process holds it),
    interrupted (a checkpoint to resume), aborted (a folder without one) or to do."""
    from rcmac.training.rundir import held_elsewhere, run_finished

    if run_finished(folder):
        return FINISHED
    if not folder.exists():
        return TODO
    if held_elsewhere(folder):
        return RUNNING
    if (folder / "checkpoints" / "latest.pt").exists():
        return INTERRUPTED
    return ABORTED


@functools.lru_cache(maxsize=256)
def _experiment(overrides: tuple[str, ...]) -> tuple[dict, tuple[str, ...]]:
    """The experiment ``rcmac-train overrides...`` runs (flattened, nulls kept) and its
    config-group choices as overrides (``algo=X``, ``agent@algo.evader=Y``, ``scenario=Z``,
    presets' choices included): what an option added to the project later defaults to."""
    from omegaconf import OmegaConf, open_dict

    from rcmac.cli import compose_config
    from rcmac.report import experiment_of

    try:
        cfg = compose_config(list(overrides), return_hydra_config=True)
    except Exception as err:  # Hydra's errors name the override that does not compose
        raise CampaignError(f"the campaign's overrides {' '.join(overrides)} do not compose: "
                            f"{str(err).splitlines()[0]}") from err
    choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
    with open_dict(cfg):
        del cfg["hydra"]
    groups = tuple(f"{k}={v}" for k, v in choices.items()
                   if v is not None and not k.startswith("hydra/"))
    return experiment_of(OmegaConf.to_container(cfg, resolve=True), keep_null=True), groups


def _named(key: str, names: list[str]) -> bool:
    return any(key == n or key.startswith(n + ".") for n in names)


def _listed(diff: list[str], most: int = 6) -> str:
    """The first ``most`` of :func:`differences`' lines, and how many more there are."""
    return "; ".join(diff[:most]) + (f"; and {len(diff) - most} more" if len(diff) > most else "")


def differences(run: RunSpec, folder: Path | None = None) -> list[str]:
    """Where the config saved in ``folder`` (default: the run's own) is not the experiment
    the campaign file asks for: one ``key: X here, Y in the file`` line each, none if the
    same.

    Compared as the report pools runs (``rcmac.report.experiment_of``: without the seed,
    the folder and logging keys; null is a value). An option the project gained after the
    run was made is absent from its config: the same experiment where the file leaves it at
    the default of the config groups the file chooses, another where the file sets it. For
    an interrupted run (``checkpoints/latest.pt``, no summary) the budget, evaluation and
    logging keys that the file's overrides name do not count: its resume takes them from
    the file (``rcmac.cli.RESUMABLE``)."""
    from rcmac.report import experiment_of
    from rcmac.training.rundir import run_finished

    folder = run.folder if folder is None else Path(folder)
    cfg_file = folder / "config.yaml"
    if not cfg_file.exists():
        return []  # (a folder killed before it wrote one: aborted, started again)
    try:
        saved_cfg = yaml.safe_load(cfg_file.read_text()) or {}
        saved = experiment_of(saved_cfg, keep_null=True)
    except (OSError, yaml.YAMLError, AttributeError) as err:
        return [f"config.yaml: unreadable ({err.__class__.__name__})"]
    want, groups = _experiment(run.overrides)
    base, _ = _experiment(groups)
    resumed = [] if run_finished(folder) else [_key(o) for o in run.resumable_overrides()]

    def shown(d: dict, k: str) -> str:
        return d[k] if k in d else "unset"

    lines = []
    for k in sorted(set(saved) | set(want)):
        if saved.get(k) == want.get(k):
            continue
        if k not in saved and want[k] == base.get(k):
            continue  # an option added later, at its default: what the run did
        if k not in want and k not in base:
            continue  # an option the project no longer has
        if _named(k, resumed):
            continue  # the resume takes it from the file
        lines.append(f"{k}: {shown(saved, k)} here, {shown(want, k)} in the file")
    return lines


def _last_row(folder: Path) -> dict[str, str] | None:
    """A run's last row of ``metrics/train.csv`` (None: no row yet)."""
    try:
        lines = (folder / "metrics" / "train.csv").read_text().splitlines()
        return dict(zip(lines[0].split(","), lines[-1].split(","), strict=False))
    except (IndexError, OSError):
        return None


def _budget(folder: Path) -> dict:
    """A run's ``train`` section of ``config.yaml`` (empty if unreadable)."""
    try:
        train = yaml.safe_load((folder / "config.yaml").read_text())["train"]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return {}
    return train if isinstance(train, dict) else {}


def _progress(folder: Path) -> str:
    """How far a run has got: frames of its budget and minutes, from its last log row."""
    row = _last_row(folder)
    try:
        frames, minutes = float(row["frames"]), float(row.get("elapsed_s", "nan")) / 60
    except (TypeError, KeyError, ValueError):
        return ""
    budget = _budget(folder).get("max_frames")
    of = f" of {budget:,} ({frames / budget:.0%})" if isinstance(budget, int) and budget else ""
    return f"{frames:,.0f}{of} frames, {minutes:.1f} min"


def status(campaign: Campaign) -> list[tuple[RunSpec, str, str]]:
    """Every run with its state and progress (a stale run: where it differs)."""
    rows = []
    for r in campaign.runs:
        s = run_state(r.folder)
        diff = differences(r) if s in (FINISHED, INTERRUPTED) else []
        if diff:
            rows.append((r, STALE, f"was {s}; differs from the file in "
                                   + ", ".join(d.partition(":")[0] for d in diff)))
        else:
            rows.append((r, s, _progress(r.folder) if s != FINISHED else ""))
    return rows


def stale_runs(runs: list[RunSpec]) -> list[tuple[RunSpec, list[str]]]:
    """The finished or interrupted runs of ``runs`` that :func:`differences` finds stale."""
    return [(r, d) for r in runs if run_state(r.folder) in (FINISHED, INTERRUPTED)
            for d in [differences(r)] if d]


def refuse_stale(stale: list[tuple[RunSpec, list[str]]]) -> None:
    """:class:`CampaignError` listing each stale run and how it differs, with the fix."""
    if not stale:
        return
    lines = [f"{len(stale)} run folder(s) hold another experiment than the campaign file "
             "asks for:"]
    for r, diff in stale:
        lines.append(f"  {r.folder}: {_listed(diff)}")
    lines.append("move them away (or put the file back), or run again with --set-aside to "
                 "move them to <folder>.stale-<n> and start them again")
    raise CampaignError("\n".join(lines))


def compact(folder: Path, keep_snapshots: bool = True) -> int:
    """A finished run without what only a resume needs: ``final.pt`` rewritten with the
    policies alone (as ``best.pt`` is; what evaluation, cross-play and the tournament read),
    the interval checkpoints and ``latest.pt`` (the replay, about 90 MB each in A) deleted,
    and the snapshots too unless ``keep_snapshots``. Returns the bytes freed."""
    import shutil

    import torch

    from rcmac.checkpoint import save_checkpoint
    from rcmac.training.rundir import run_finished

    if not run_finished(folder):
        raise CampaignError(f"{folder}: not finished; only a finished run is compacted")
    ckpt = folder / "checkpoints"
    before = sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())
    final = ckpt / "final.pt"
    state = torch.load(final, map_location="cpu", weights_only=False)
    if state.get("kind") != "policies":
        save_checkpoint({"config": state["config"], "kind": "policies",
                         "algorithms": state["algorithms"], "counters": state["counters"],
                         "elapsed_s": state.get("elapsed_s")}, final)
    for f in [*ckpt.glob("ckpt_*.pt"), ckpt / "latest.pt"]:
        f.unlink(missing_ok=True)
    if not keep_snapshots:
        shutil.rmtree(folder / "snapshots", ignore_errors=True)
    return before - sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())


#: what an archived run keeps: everything the report, the tournament and a skip read
ARCHIVED = ("config.yaml", "eval/summary.json", "eval/panel.json", "eval/episodes.csv",
            "metrics/episodes.csv", "metrics/train.csv", "metrics/panel.jsonl",
            "metrics/train_summary.json", "checkpoints/final.pt")


def archive(campaign: Campaign, dest: Path) -> list[str]:
    """Copy every finished run's results (numbers, logs, ``final.pt``'s policies, about
    1 MB a run in A), the tournaments played (``<scenario>/tournament/``) and, once a
    scenario's runs are all finished, the snapshots its same-wall-time tournament reads
    (:func:`_archive_walltime_snapshots`) to ``dest`` in
    the campaign's layout: a folder small enough to keep (commit, copy to another machine)
    that :func:`restore` puts back."""
    import shutil

    done = []
    for r in campaign.runs:
        if run_state(r.folder) != FINISHED:
            continue
        diff = differences(r)
        if diff:
            print(f"{r.name}: not archived, another experiment than the file's "
                  f"({_listed(diff, 1)})", file=sys.stderr)
            continue
        if not _compacted(r.folder):
            compact(r.folder, campaign.keep_snapshots)
        target = Path(dest) / r.scenario / r.algorithm / f"seed{r.seed}"
        for name in ARCHIVED:
            src = r.folder / name
            if src.exists():
                (target / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, target / name)
        done.append(r.name)
    for s in {r.scenario for r in campaign.runs if r.name in done}:  # the tournaments
        played = campaign.out / s / "tournament"                     # played on them
        if played.is_dir():
            shutil.copytree(played, Path(dest) / s / "tournament", dirs_exist_ok=True)
        _archive_walltime_snapshots(campaign, s, done, Path(dest))
    return done


def _archive_walltime_snapshots(campaign: Campaign, scenario: str, done: list[str],
                                dest: Path) -> None:
    """Once every run of ``scenario`` is archived, each run's two policy snapshots that the
    same-wall-time tournament reads (its newest hunters and evader snapshots taken by the
    training time of the scenario's fastest run), so that a restored campaign can play it."""
    import shutil

    from rcmac.tournament import sources

    runs = [r for r in campaign.runs if r.scenario == scenario]
    if any(r.name not in done for r in runs):
        return
    try:
        hunters, evaders, _ = sources(runs, "walltime")  # the tournament's own pick
    except ValueError:  # no run knows its training time: no same-wall-time tournament
        return
    for _, algorithm, spec in hunters + evaders:
        if not algorithm.startswith("scripted"):
            target = dest / Path(spec).relative_to(campaign.out)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(spec, target)


def restore(campaign: Campaign, src: Path, refused: list[str] | None = None) -> list[str]:
    """Put archived runs back into the campaign's folder where it has none of them (an
    archived run is finished: the next call skips it) and the archived tournaments where it
    has none (:func:`rcmac.tournament.play_tournament` reads one back only if it was played
    on the same policies); returns the runs restored. An archived run of another experiment than
    the file's (:func:`differences`) is left out, with why in ``refused``."""
    import shutil

    back = []
    for r in campaign.runs:
        archived = Path(src) / r.scenario / r.algorithm / f"seed{r.seed}"
        if not archived.is_dir() or r.folder.exists():
            continue
        from rcmac.training.rundir import run_finished

        if not run_finished(archived):
            continue
        diff = differences(r, archived)
        if diff:
            if refused is not None:
                refused.append(f"{r.name}: not restored, another experiment ({_listed(diff)})")
            continue
        shutil.copytree(archived, r.folder)
        back.append(r.name)
    for s in campaign.scenarios():  # a tournament is replayed when its runs differ
        kept, played = Path(src) / s / "tournament", campaign.out / s / "tournament"
        if kept.is_dir() and not played.exists():
            shutil.copytree(kept, played)
    return back


def _compacted(folder: Path) -> bool:
    return not (folder / "checkpoints" / "latest.pt").exists()


def _aside(folder: Path, why: str = "aborted") -> Path:
    for n in itertools.count(1):
        dst = folder.with_name(f"{folder.name}.{why}-{n}")
        if not dst.exists():
            folder.rename(dst)
            return dst
    raise AssertionError  # pragma: no cover


def command_for(run: RunSpec, set_aside: bool = False) -> list[str] | None:
    """The command that brings ``run`` forward (None: finished or running elsewhere). A
    stale run (:func:`differences`) is refused, or with ``set_aside`` moved to
    ``FOLDER.stale-<n>`` and started again."""
    state = run_state(run.folder)
    if state in (FINISHED, INTERRUPTED):
        diff = differences(run)
        if diff and not set_aside:
            refuse_stale([(run, diff)])
        if diff:
            moved = _aside(run.folder, "stale")
            print(f"{run.name}: another experiment than the file's ({_listed(diff, 1)}); "
                  f"moved to {moved.name}, started again", flush=True)
            return run.train_command()
    if state in (FINISHED, RUNNING):
        return None
    if state == INTERRUPTED:
        return run.resume_command()
    if state == ABORTED:
        moved = _aside(run.folder)
        print(f"{run.name}: no checkpoint in {run.folder}; moved to {moved.name}, started again",
              flush=True)
    return run.train_command()


# ------------------------------------------------------------------------------ runner
class _Pool:
    """At most ``jobs`` rcmac-train processes at once; SIGTERM/SIGINT stop them all (each
    checkpoints before it exits, so the next call resumes it)."""

    def __init__(self, jobs: int, logs: Path, after=None):
        self.jobs, self.logs, self.after = jobs, logs, after
        self.live: dict[subprocess.Popen, tuple[RunSpec, float]] = {}
        self.failed: list[tuple[RunSpec, int]] = []
        self.done: list[RunSpec] = []
        self.stopping = False

    def start(self, run: RunSpec, cmd: list[str]) -> None:
        self.logs.mkdir(parents=True, exist_ok=True)
        log = (self.logs / f"{run.scenario}_{run.algorithm}_seed{run.seed}.log").open("a")
        log.write(f"\n# {time.strftime('%Y-%m-%d %H:%M:%S')}  {shlex.join(cmd)}\n")
        log.flush()
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                             start_new_session=True)  # our signals are forwarded, not shared
        log.close()
        self.live[p] = (run, time.time())
        verb = "resumes" if "resume=" in " ".join(cmd) else "starts"
        print(f"[{time.strftime('%H:%M:%S')}] {run.name} {verb} (pid {p.pid})", flush=True)

    def wait_one(self) -> None:
        while True:
            for p, (run, t0) in list(self.live.items()):
                rc = p.poll()
                if rc is None:
                    continue
                del self.live[p]
                took = (time.time() - t0) / 60
                if rc == 0 and run_state(run.folder) == FINISHED:
                    self.done.append(run)
                    if self.after is not None:
                        self.after(run)
                    print(f"[{time.strftime('%H:%M:%S')}] {run.name} finished ({took:.1f} min)",
                          flush=True)
                else:
                    self.failed.append((run, rc))
                    print(f"[{time.strftime('%H:%M:%S')}] {run.name} stopped with status {rc} "
                          f"after {took:.1f} min; see {self.logs}", flush=True)
                return
            time.sleep(1.0)

    def stop(self, signum: int) -> None:
        self.stopping = True
        for p in self.live:
            try:
                p.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass


def run_campaign(campaign: Campaign, jobs: int | None = None,
                 only: set[str] | None = None, set_aside: bool = False) -> int:
    """Bring every run of ``campaign`` (of the scenarios in ``only``) to finished; return the
    number that failed. Stale runs (:func:`differences`) are refused before anything starts
    (:class:`CampaignError`), or with ``set_aside`` moved away and started again."""
    def after(run: RunSpec) -> None:
        if campaign.compact:
            freed = compact(run.folder, campaign.keep_snapshots)
            print(f"  {run.name}: compacted ({freed / 2**20:.0f} MB of resume checkpoints "
                  "removed; final.pt keeps the policies)", flush=True)

    pool = _Pool(jobs or campaign.jobs, campaign.out / "logs", after)
    pending = [r for r in campaign.runs if only is None or r.scenario in only]
    if not set_aside:
        refuse_stale(stale_runs(pending))
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}

    def handler(signum, frame):
        print(f"\n{signal.Signals(signum).name}: stopping the running trainings (each writes "
              "a checkpoint); run the same command again to resume them", flush=True)
        pool.stop(signum)

    for s in previous:
        signal.signal(s, handler)
    try:
        for run in pending:
            if pool.stopping:
                break
            try:
                cmd = command_for(run, set_aside)
            except CampaignError as err:  # became stale since the check (another process)
                print(f"rcmac-campaign: {err}", file=sys.stderr, flush=True)
                pool.failed.append((run, 2))
                continue
            if cmd is None:
                continue
            while len(pool.live) >= pool.jobs:
                pool.wait_one()
            if pool.stopping:
                break
            pool.start(run, cmd)
        while pool.live:
            pool.wait_one()
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    if pool.stopping:
        return -1
    return len(pool.failed)


def _done_share(folder: Path) -> float:
    """The share of its budget (frames, or minutes) a run has trained so far (0 if
    unknown)."""
    row, train = _last_row(folder), _budget(folder)
    try:
        if train.get("max_frames"):
            share = float(row["frames"]) / float(train["max_frames"])
        else:  # a budget of minutes (or of episodes: not estimated, 0)
            share = float(row["elapsed_s"]) / (60.0 * float(train["max_minutes"]))
        return min(max(share, 0.0), 1.0)
    except (TypeError, KeyError, ValueError):
        return 0.0


def _hours(minutes: float) -> str:
    return f"{minutes / 60:.1f} h" if minutes >= 60 else f"{minutes:.0f} min"


def estimate(rows: list[tuple[RunSpec, str, str]], jobs: int) -> list[str]:
    """How long the runs still to go will train, per scenario: each run's training minutes
    read from the finished runs of its scenario and algorithm (of its scenario where its
    algorithm has none), the part an interrupted run has done taken off, the sum shared by
    ``jobs`` runs at once. A scenario without a finished run is not estimated. Training
    only: each run's test games and panel come on top. Shown by ``--status``."""
    from rcmac.tournament import training_seconds

    took: dict[tuple[str, str], list[float]] = {}
    for r, s, _ in rows:
        t = training_seconds(r.folder) if s == FINISHED else None
        if t is not None:
            took.setdefault((r.scenario, r.algorithm), []).append(t / 60)
    lines = []
    for scen in dict.fromkeys(r.scenario for r, _, _ in rows):
        left = [(r, s) for r, s, _ in rows if r.scenario == scen and s != FINISHED]
        if not left:
            continue
        own = [m for (sc, _), ms in took.items() if sc == scen for m in ms]
        to_go = f"{len(left)} run{'s' if len(left) > 1 else ''} to go"
        if not own:
            lines.append(f"{scen}: {to_go}; none finished yet, so no estimate")
            continue
        total = longest = 0.0
        for r, s in left:
            ms = took.get((scen, r.algorithm)) or own
            done = _done_share(r.folder) if s in (INTERRUPTED, RUNNING) else 0.0
            minutes = sum(ms) / len(ms) * (1.0 - done)
            total, longest = total + minutes, max(longest, minutes)
        at_once = min(max(jobs, 1), len(left))  # a run is not shared between jobs
        wall = max(total / at_once, longest)
        lines.append(f"{scen}: {to_go}, about {_hours(total)} of training, {_hours(wall)} "
                     f"at {at_once} at once (from the {len(own)} finished runs' "
                     f"{min(own):.0f}-{max(own):.0f} min; test games on top)")
    return lines


def print_status(campaign: Campaign, jobs: int | None = None) -> dict[str, int]:
    rows = status(campaign)
    width = max(len(r.name) for r, _, _ in rows)
    counts: dict[str, int] = {}
    for r, s, prog in rows:
        counts[s] = counts.get(s, 0) + 1
        print(f"{r.index:3d}  {r.name:<{width}s}  {s:<11s}  {prog}")
    print(", ".join(f"{n} {s}" for s, n in counts.items()) + f" of {len(rows)} runs "
          f"in {campaign.out}")
    for line in estimate(rows, jobs or campaign.jobs):
        print(f"  {line}")
    return counts


def slurm_command(campaign: Campaign, spec: str) -> str:
    """An sbatch line that runs the campaign as a SLURM array, one task per run."""
    return (f"sbatch --array=0-{len(campaign.runs) - 1} --cpus-per-task=1 --time=02:00:00 "
            f"--output={campaign.out}/logs/slurm_%a.log --wrap "
            f"\"rcmac-campaign {spec} --task \\$SLURM_ARRAY_TASK_ID\"")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="rcmac-campaign", description=__doc__.split("\n\n")[0])
    p.add_argument("spec", help="the campaign file (e.g. rcmac/campaigns/comparison.yaml)")
    p.add_argument("--out", help="the campaign's folder (default: the file's out)")
    p.add_argument("--jobs", type=int, help="runs at once (default: the file's jobs)")
    p.add_argument("--only", nargs="+", metavar="SCENARIO", help="these scenarios only")
    p.add_argument("--status", action="store_true", help="say where each run stands; run nothing")
    p.add_argument("--list", action="store_true", help="print each run's command; run nothing")
    p.add_argument("--task", type=int, help="bring the run with this index forward, alone")
    p.add_argument("--slurm", action="store_true", help="print the sbatch command for a cluster")
    p.add_argument("--compact", action="store_true",
                   help="compact every finished run now (done after each run by default)")
    p.add_argument("--archive", metavar="DIR",
                   help="copy the finished runs' results and policies to DIR (small: keep it)")
    p.add_argument("--restore", metavar="DIR",
                   help="put the runs archived in DIR back, where the campaign has none")
    p.add_argument("--set-aside", action="store_true",
                   help="move the runs of another experiment than the file's (stale) to "
                        "<folder>.stale-<n> and start them again, instead of refusing")
    p.add_argument("--no-report", action="store_true",
                   help="do not play the tournament and write the report at the end")
    args = p.parse_args(argv)
    try:
        campaign = load_campaign(args.spec, args.out)
        if args.only:
            missing = set(args.only) - set(campaign.scenarios())
            if missing:
                raise CampaignError(f"--only {' '.join(sorted(missing))}: not in the campaign "
                                    f"({', '.join(campaign.scenarios())})")
    except CampaignError as err:
        print(f"rcmac-campaign: {err}", file=sys.stderr)
        return 2
    if args.jobs is not None and args.jobs < 1:
        print("rcmac-campaign: --jobs must be >= 1", file=sys.stderr)
        return 2
    try:
        return _dispatch(args, campaign)
    except CampaignError as err:
        print(f"rcmac-campaign: {err}", file=sys.stderr)
        return 2


def _dispatch(args: argparse.Namespace, campaign: Campaign) -> int:
    if args.status:
        print_status(campaign, args.jobs)
        return 0
    if args.list:
        for r in campaign.runs:
            print(f"{r.index:3d}  {shlex.join(r.train_command()[1:])}")
        return 0
    if args.slurm:
        print(slurm_command(campaign, args.spec))
        return 0
    if args.archive:
        done = archive(campaign, Path(args.archive))
        print(f"archived {len(done)} finished runs to {args.archive}")
        return 0
    if args.restore:
        refused: list[str] = []
        back = restore(campaign, Path(args.restore), refused)
        print(f"restored {len(back)} runs from {args.restore}" +
              (f": {', '.join(back)}" if back else ""))
        for line in refused:
            print(f"  {line}")
        return 0
    if args.compact:
        for r in campaign.runs:
            if run_state(r.folder) == FINISHED:
                freed = compact(r.folder, campaign.keep_snapshots)
                print(f"{r.name}: {freed / 2**20:.0f} MB freed")
        return 0
    if args.task is not None:
        if not 0 <= args.task < len(campaign.runs):
            print(f"rcmac-campaign: --task {args.task}: the campaign has runs 0 to "
                  f"{len(campaign.runs) - 1}", file=sys.stderr)
            return 2
        run = campaign.runs[args.task]
        cmd = command_for(run, args.set_aside)
        if cmd is None:
            print(f"{run.name}: {run_state(run.folder)}; nothing to do")
            return 0
        print(f"{run.name}: {shlex.join(cmd)}", flush=True)
        rc = subprocess.call(cmd)
        if rc == 0 and campaign.compact and run_state(run.folder) == FINISHED:
            compact(run.folder, campaign.keep_snapshots)
        return rc
    t0 = time.time()
    only = set(args.only) if args.only else None
    failed = run_campaign(campaign, args.jobs, only, args.set_aside)
    print(f"campaign {campaign.name}: {(time.time() - t0) / 60:.1f} min in this sitting")
    counts = print_status(campaign, args.jobs)
    if failed < 0:
        return 130
    if not args.no_report and counts.get(FINISHED, 0):
        from rcmac.tournament import write_tournaments

        for path in write_tournaments(campaign, only):
            print(f"tournament: {path}")
        from rcmac.report import write_report

        print(f"report: {write_report(campaign.out, command=f'rcmac-campaign {args.spec}')}")
    return 1 if failed else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
