"""The memory a training run will need, estimated before anything big is allocated.

A run's memory is mostly the replay (``train.buffer_size`` transitions per learning group,
allocated at the first write), the games in progress with the collector's batches
(``env.num_envs``), and the networks with their target copies, gradients and optimiser
moments (``algo.<group>.num_cells``). :func:`check_memory` sizes each from one game of the
configured env and refuses a run that cannot fit, with the key to lower, instead of
failing when the allocation is refused.
"""

from __future__ import annotations

import os

import torch

from rcmac.envs.groups import GROUPS

# networks per group (actor, critics and their targets, competitor, prior / approximate
# policies), each with its gradient and two Adam moments: a generous upper count
_NETWORKS = 8
_COPIES = 4
_FLOAT = 4


def available_bytes(device: str = "cpu") -> tuple[int, str]:
    """Bytes free for a new allocation on ``device`` and what was read: the free memory of
    a CUDA device, else the kernel's ``MemAvailable`` (page cache that can be dropped
    counted as free), else the free physical pages."""
    dev = torch.device(device)
    if dev.type == "cuda" and torch.cuda.is_available():
        free, _ = torch.cuda.mem_get_info(dev)
        return int(free), f"free on {dev}"
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024, "available on this machine"
    except OSError:
        pass
    try:
        return (os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"),
                "available on this machine")
    except (ValueError, OSError, AttributeError):
        return -1, "unknown"


def _mlp_params(dims: list[int]) -> int:
    return sum(a * b + b for a, b in zip(dims, dims[1:], strict=False))


def estimate_memory(cfg) -> dict[str, dict]:
    """``{part: {"bytes": ..., "key": the config key that sizes it, "detail": ...}}`` for
    the replay, the games and the networks of the run ``cfg`` (a composed config)."""
    from rcmac.envs.config import make_env
    from rcmac.training.replay import group_transitions

    # one game, on the CPU: the sizes of a step and of a transition
    env = make_env(cfg.env, cfg.scenario, seed=0, num_envs=1, device="cpu")
    step = env.rand_step(env.reset())
    algo = cfg.algo
    learning = [g for g in GROUPS if g in algo and not algo[g].get("frozen", False)
                and "num_cells" in algo[g]]
    per_transition = {}
    for g in learning:
        tr = group_transitions(step.unsqueeze(-1), g)
        other = tr.get((g, "other_action"))
        # + the learner's extra keys (predicted / next others' actions) and the index
        per_transition[g] = tr.bytes() + 2 * other.numel() * other.element_size() + 8
    t = cfg.train
    buffer_size = int(t.buffer_size)
    replay = buffer_size * sum(per_transition.values())
    num_envs = int(cfg.env.num_envs)
    # a game's step and its next step, for each step of a collected batch, plus the games'
    # own state and the transitions made from the batch
    per_game = (step.bytes() * (int(t.steps_per_batch) + 4)
                + int(t.steps_per_batch) * sum(per_transition.values()))
    games = num_envs * per_game
    state_dim = step.get("state").shape[-1]
    actions = sum(step.get((g, "action")).shape[-2] * step.get((g, "action")).shape[-1]
                  for g in GROUPS)
    nets, widest = 0, ("", 0)
    for g in GROUPS:
        if g not in algo or "num_cells" not in algo[g]:
            continue
        cells = [int(c) for c in algo[g].num_cells]
        obs = step.get((g, "observation"))
        n_agents, act = obs.shape[-2], step.get((g, "action")).shape[-1]
        params = _mlp_params([state_dim + obs.shape[-1] + actions, *cells, 2 * act])
        copies = 1 if algo[g].get("share_params", True) else n_agents
        size = params * copies * _NETWORKS * _COPIES * _FLOAT
        # the activations of one update's minibatch
        size += int(t.batch_size) * n_agents * sum(cells) * _NETWORKS * _COPIES * _FLOAT
        nets += size
        if size > widest[1]:
            widest = (g, size)
    return {
        "replay": {"bytes": replay, "key": "train.buffer_size",
                   "detail": f"{len(per_transition)} groups x {buffer_size:,} transitions x "
                             f"~{max(per_transition.values(), default=0)} B"},
        "games": {"bytes": games, "key": "env.num_envs",
                  "detail": f"{num_envs:,} games x ~{_human(per_game)}"},
        "networks": {"bytes": nets, "key": f"algo.{widest[0]}.num_cells",
                     "detail": "networks, targets, gradients and optimiser moments"},
    }


def _human(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} PB"


def memory_problem(cfg, available: int | None = None) -> str | None:
    """One line naming the part that does not fit and the key to lower, or None when the
    estimate fits in the memory available (``available``: bytes, default read here)."""
    parts = estimate_memory(cfg)
    total = sum(p["bytes"] for p in parts.values())
    where = "available"
    if available is None:
        available, where = available_bytes(str(cfg.device))
        if available < 0:  # nothing to compare with
            return None
    if total <= available:
        return None
    name, big = max(parts.items(), key=lambda kv: kv[1]["bytes"])
    value = {"train.buffer_size": cfg.train.buffer_size, "env.num_envs": cfg.env.num_envs}.get(
        big["key"])
    if value is None:
        value = list(cfg.algo[big["key"].split(".")[1]].num_cells)
    rest = ", ".join(f"{k} ~{_human(p['bytes'])}" for k, p in parts.items() if k != name)
    return (f"{big['key']}={value}: the run needs about {_human(total)} of memory ({name} "
            f"~{_human(big['bytes'])}: {big['detail']}; {rest}), but {_human(available)} "
            f"is {where}; lower {big['key']}")


def check_memory(cfg) -> None:
    """Raises :class:`~rcmac.training.config.ConfigError` (one line) when the run ``cfg``
    would not fit in memory; see :func:`memory_problem`."""
    from rcmac.training.config import ConfigError

    problem = memory_problem(cfg)
    if problem is not None:
        raise ConfigError(problem)


__all__ = ["available_bytes", "check_memory", "estimate_memory", "memory_problem"]
