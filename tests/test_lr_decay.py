"""Learning rates that fall over the budget (train.lr_decay): every optimiser of a decaying
group keeps its rate up to ``start`` and falls linearly to ``to`` times it at the end; the
other group is untouched, the rate travels with a checkpoint, bad configs are named."""

import csv

import pytest
from omegaconf import OmegaConf

from rcmac.checkpoint import load_resumable
from rcmac.training.config import LrDecayConfig, TrainConfig
from tests.test_training import compose_cfg

DECAY = "+train.lr_decay.hunters={start: 0.5, to: 0.1}"


def rates(algo) -> dict[str, float]:
    return {k: g["lr"] for k, o in algo.optimizers.items() for g in o.param_groups}


def test_the_factor_holds_then_falls_linearly_to_its_end_value():
    d = LrDecayConfig(start=0.5, to=0.1)
    assert [d.factor(u) for u in (0.0, 0.5, 0.75, 1.0, 1.2)] == pytest.approx(
        [1.0, 1.0, 0.55, 0.1, 0.1])
    assert LrDecayConfig(start=0.0, to=0.0).factor(0.25) == pytest.approx(0.75)


def test_lr_decay_configs_are_checked(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="start"):
        TrainConfig(lr_decay={"hunters": {"start": 1.0}})
    with pytest.raises(ValueError, match="to="):
        TrainConfig(lr_decay={"hunters": {"to": 1.5}})
    with pytest.raises(ValueError, match="unknown key"):
        TrainConfig(lr_decay={"hunters": {"strat": 0.5}})
    with pytest.raises(ValueError, match="no such group"):
        Trainer(compose_cfg(tmp_path / "a", "+train.lr_decay.prey={to: 0.1}"))
    with pytest.raises(ValueError, match="start=None: must be a number"):
        TrainConfig(lr_decay={"hunters": {"start": None}})
    with pytest.raises(ValueError, match="does not learn"):
        Trainer(compose_cfg(tmp_path / "b", "agent@algo.evader=scripted",
                            "algo.evader.policy=straight", "+train.lr_decay.evader={to: 0.1}",
                            drop=("algo.evader.num_cells",)))


@pytest.mark.parametrize("algo", ["rcmac", "masac", "maddpg"])
def test_every_optimiser_of_the_group_falls_and_the_other_group_keeps_its_rate(tmp_path, algo):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=1000",
                      f"agent@algo.hunters={algo}", f"agent@algo.evader={algo}",
                      "algo.hunters.lr=0.001", "algo.evader.lr=0.001", DECAY,
                      drop=("train.episodes",))
    trainer = Trainer(cfg)
    hunters, evader = trainer.algos["hunters"], trainer.algos["evader"]
    seen = []
    for frames in (0, 500, 750, 1000):
        trainer.counters["frames"] = frames
        trainer._schedule_lr()
        seen.append(rates(hunters))
        assert set(rates(evader).values()) == {0.001}
    for r, want in zip(seen, (1e-3, 1e-3, 5.5e-4, 1e-4), strict=True):
        assert r == pytest.approx(dict.fromkeys(r, want)), r  # every network
        assert {"actor", "qvalue"} <= set(r) and (algo == "maddpg" or "alpha" in r), set(r)
    assert trainer.lr_factor("hunters") == pytest.approx(0.1) and trainer.lr_factor("evader") == 1


def test_a_run_ends_at_the_final_rate_logs_it_and_a_resume_keeps_the_configured_rate(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=1024",
                      "train.log_every_batches=2", "algo.hunters.lr=0.001", DECAY,
                      drop=("train.episodes",))
    trainer = Trainer(cfg)
    trainer.train()
    final = list(rates(trainer.algos["hunters"]).values())
    assert final == pytest.approx([1e-4] * len(final))
    rows = list(csv.DictReader((tmp_path / "metrics" / "train.csv").open()))
    factors = [float(r["hunters/lr_factor"]) for r in rows]
    assert factors[0] == 1.0 and factors[-1] == pytest.approx(0.1)
    assert all(a >= b for a, b in zip(factors, factors[1:], strict=False))
    # resumed with a longer budget: the schedule stretches to it, and the rate is computed
    # from the configured one, not from the decayed rate the checkpoint's optimiser holds
    state = load_resumable(tmp_path)
    longer = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=2048",
                         "algo.hunters.lr=0.001", DECAY, drop=("train.episodes",))
    trainer.release_run_dir()
    resumed = Trainer(longer, resume=state)
    resumed._schedule_lr()
    again = list(rates(resumed.algos["hunters"]).values())
    assert again == pytest.approx([1e-3] * len(again))  # half of the new budget: factor 1


def test_a_run_saved_before_lr_decay_existed_resumes_without_decay(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=512",
                      drop=("train.episodes",))
    Trainer(cfg).train()
    state = load_resumable(tmp_path)
    del state["config"]["train"]["lr_decay"]
    older = OmegaConf.create(state["config"])
    resumed = Trainer(older, resume=state)
    assert resumed._lr_decay == {} and resumed.lr_factor("hunters") == 1.0
