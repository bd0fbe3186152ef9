"""Both groups' learners rebuilt from a checkpoint: what ``rcmac-eval``, ``rcmac-export`` and
``rcmac.load`` read (weights only; the run's own warm starts are not applied again)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from rcmac.algorithms import build_algorithms
from rcmac.checkpoint import load_checkpoint
from rcmac.envs.config import make_env


def load_algorithms(checkpoint: str | Path, device: str = "cpu") -> tuple[DictConfig, dict, dict]:
    """``(config, {group: Algorithm}, state)`` of a checkpoint file or run folder.

    Raises :class:`rcmac.checkpoint.CheckpointError` naming the file when it is missing,
    truncated or of an unknown format.
    """
    state = load_checkpoint(checkpoint, map_location=device)
    cfg = OmegaConf.create(state["config"])
    probe = make_env(cfg.env, cfg.scenario, num_envs=1, device=device, compile_step=False)
    # the weights come from this checkpoint, not from the run's own warm starts
    algos = build_algorithms(OmegaConf.to_container(cfg.algo, resolve=True), probe, device,
                             warm_start=False)
    for g, a in algos.items():
        a.load_state_dict(state["algorithms"][g])
    return cfg, algos, state
