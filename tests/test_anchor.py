"""The pull towards the panel's best policy (train.anchor): once the fixed-opponent panel
has kept a best policy for a group, every minibatch of that group is labelled with the
kept policy's actions and the actor's loss pulls its deterministic action towards them;
the anchor follows each new best, survives a resume, and bad configs are named."""

import csv

import pytest
import torch

from rcmac.training.config import TrainConfig
from tests.test_training import compose_cfg

PANEL = ("train.panel_every_min=null", "train.panel_every_batches=3",
         "train.panel_episodes=2", "train.panel_jitters=[0.0]")
ANCHOR = "+train.anchor.hunters={weight: 5.0}"


def test_anchor_configs_are_checked(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="weight=0"):
        TrainConfig(anchor={"hunters": {"weight": 0}}, panel_every_batches=3)
    with pytest.raises(ValueError, match="unknown key"):
        TrainConfig(anchor={"hunters": {"wieght": 1.0}}, panel_every_batches=3)
    with pytest.raises(ValueError, match="no panel during training"):
        TrainConfig(anchor={"hunters": {"weight": 1.0}})
    with pytest.raises(ValueError, match="no such group"):
        Trainer(compose_cfg(tmp_path / "a", *PANEL, "+train.anchor.prey={weight: 1.0}"))
    with pytest.raises(ValueError, match="does not learn"):
        Trainer(compose_cfg(tmp_path / "b", *PANEL, "agent@algo.evader=scripted",
                            "algo.evader.policy=straight", "+train.anchor.evader={weight: 1.0}",
                            drop=("algo.evader.num_cells",)))


@pytest.mark.parametrize("algo", ["rcmac", "masac", "maddpg"])
def test_the_loss_pulls_the_deterministic_action_towards_the_label(tmp_path, algo):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, *PANEL, ANCHOR, "train.episodes=100000", "train.max_frames=512",
                      f"agent@algo.hunters={algo}", drop=("train.episodes",))
    trainer = Trainer(cfg)
    trainer.train()
    hunters = trainer.algos["hunters"]
    assert hunters.anchor_weight == 5.0
    batch = trainer.buffers["hunters"].sample()
    mine = hunters.deterministic_action(batch).detach()
    batch.set(("hunters", "anchor_action"), (mine + 0.1).clamp(-1, 1))
    terms = hunters.imitation_terms(batch)
    want = ((mine - (mine + 0.1).clamp(-1, 1)) ** 2).sum(-1).mean()
    torch.testing.assert_close(terms["anchor_mse"], want)
    torch.testing.assert_close(terms["loss_anchor"].detach(), 5.0 * want)
    # the gradient reaches the actor and moves its action towards the label
    actor = [p for p in hunters.parameters() if p.requires_grad]
    grads = torch.autograd.grad(terms["loss_anchor"], actor, allow_unused=True)
    assert any(g is not None and g.abs().sum() > 0 for g in grads)
    # without a label the term is absent (the evader has no anchor)
    assert "loss_anchor" not in trainer.algos["evader"].imitation_terms(
        trainer.buffers["evader"].sample())


def test_the_anchor_is_the_panels_best_policy_and_survives_a_resume(tmp_path):
    from rcmac.checkpoint import load_checkpoint, load_resumable
    from rcmac.training.trainer import Trainer

    overrides = (*PANEL, ANCHOR, "train.episodes=100000", "train.max_frames=1024",
                 "train.checkpoint_every_min=null", "train.checkpoint_every_batches=4")
    trainer = Trainer(compose_cfg(tmp_path, *overrides, drop=("train.episodes",)))
    assert trainer._anchors == {}  # no panel yet: nothing to pull towards
    trainer.train()
    best = load_checkpoint(tmp_path / "checkpoints" / "best.pt")["algorithms"]["hunters"]
    anchor = trainer._anchors["hunters"].state_dict()
    for k, v in best.items():
        if torch.is_tensor(v):
            torch.testing.assert_close(anchor[k], v.to(anchor[k].device), msg=k)
    assert not any(p.requires_grad for p in trainer._anchors["hunters"].parameters())
    rows = [r for r in csv.DictReader((tmp_path / "metrics" / "train.csv").open())
            if r.get("hunters/anchor_mse")]
    assert rows and all(float(r["hunters/anchor_mse"]) >= 0 for r in rows)
    assert "evader/anchor_mse" not in rows[0] or not rows[0]["evader/anchor_mse"]
    # a resumed run pulls towards the same kept policy
    trainer.release_run_dir()
    again = Trainer(compose_cfg(tmp_path, *overrides, "train.max_frames=2048",
                                drop=("train.episodes",)), resume=load_resumable(tmp_path))
    kept = again._anchors["hunters"].state_dict()
    for k, v in best.items():
        if torch.is_tensor(v):
            torch.testing.assert_close(kept[k], v.to(kept[k].device), msg=k)


def test_with_a_margin_the_pull_is_on_only_after_the_panel_falls_below_the_best(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="margin=1.5"):
        TrainConfig(anchor={"hunters": {"margin": 1.5}}, panel_every_batches=3)
    cfg = compose_cfg(tmp_path, *PANEL, "+train.anchor.hunters={weight: 5.0, margin: 0.1}",
                      "train.episodes=100000", "train.max_frames=512", drop=("train.episodes",))
    trainer = Trainer(cfg)
    assert not trainer.anchor_on("hunters")  # no best policy yet
    trainer.train()
    rows = list(csv.DictReader((tmp_path / "metrics" / "train.csv").open()))
    assert {r["hunters/anchor_on"] for r in rows} <= {"0.0", "1.0"}
    trainer.best_panel["hunters"]["score"] = 0.8
    trainer._panel_latest["hunters"] = 0.75  # within the margin: free
    assert not trainer.anchor_on("hunters")
    trainer._panel_latest["hunters"] = 0.65  # fallen by more than it: pulled back
    assert trainer.anchor_on("hunters")
    assert not trainer.anchor_on("evader")  # no anchor configured
    # the latest score travels with a checkpoint
    assert trainer._progress_state()["panel_latest"]["hunters"] == 0.65


def test_hold_keeps_the_pull_on_after_the_first_fall_and_through_a_resume(tmp_path):
    from rcmac.checkpoint import load_resumable
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="needs a margin"):
        TrainConfig(anchor={"hunters": {"hold": True}}, panel_every_batches=3)
    anchor = "+train.anchor.hunters={weight: 5.0, margin: 0.1, hold: true}"
    overrides = (*PANEL, anchor, "train.episodes=100000", "train.max_frames=512",
                 "train.checkpoint_every_min=null", "train.checkpoint_every_batches=4")
    trainer = Trainer(compose_cfg(tmp_path, *overrides, drop=("train.episodes",)))
    trainer.train()
    best = trainer.best_panel["hunters"]["score"]
    trainer._panel_latest["hunters"] = best  # recovered, nothing fallen yet
    trainer._anchor_held.clear()
    assert not trainer.anchor_on("hunters")
    # a panel that has fallen by more than the margin switches the pull on for good
    trainer.best_panel["hunters"]["score"] = 2.0  # (above any score a panel can give)
    trainer.panel()
    assert trainer._anchor_held == {"hunters"} and trainer.anchor_on("hunters")
    trainer._panel_latest["hunters"] = 2.0  # recovered: still held
    assert trainer.anchor_on("hunters")
    trainer.save("latest")
    trainer.release_run_dir()
    again = Trainer(compose_cfg(tmp_path, *overrides, "train.max_frames=1024",
                                drop=("train.episodes",)), resume=load_resumable(tmp_path))
    assert again.anchor_on("hunters")


def test_the_anchor_comes_off_make_trains_command_and_nothing_else_does(tmp_path):
    """``'~train.anchor.hunters'`` on the command of the arm measured in
    docs/training.md#n-step-both-results (``make train``'s presets as they were then, with
    ``evader_precise``; docs/training.md#anchor): the hunters' pull is gone and every other
    setting, their entropy target at -9 included, is that command's."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from rcmac.cli import CONF_DIR
    from rcmac.training.trainer import Trainer

    base = ["+preset=[make_train,hunt,evader_guided,anchored,evader_precise]", "algo=rcmac_hunt",
            f"run_dir={tmp_path}", "algo.hunters.n_step=3", "algo.evader.n_step=2",
            "++train.group_updates.hunters=12"]
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        anchored = compose("config", overrides=base)
        free = compose("config", overrides=[*base, "~train.anchor.hunters"])
    assert "hunters" in anchored.train.anchor and "hunters" not in free.train.anchor
    anchored = OmegaConf.to_container(anchored)
    del anchored["train"]["anchor"]["hunters"]
    assert anchored == OmegaConf.to_container(free)
    assert free.algo.hunters.target_entropy == -9.0
    trainer = Trainer(free)
    assert trainer.algos["hunters"].anchor_weight == 0.0 and not trainer._anchor
    assert all(not trainer.anchor_on(g) for g in trainer.algos)
    trainer.release_run_dir()
