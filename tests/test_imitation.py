"""Imitation of a scripted guide (train.imitate): the guide labels the states a group meets,
the replay keeps the labels, the actor's loss pulls its action towards them with a weight
that falls to 0 at ``until``."""

import csv

import pytest
import torch

from rcmac.envs import AUVHuntEnv
from rcmac.policies import SCRIPTED_POLICIES, GuideLabel, make_scripted_policy
from rcmac.training.config import TrainConfig
from tests.test_training import compose_cfg


def test_the_guide_labels_the_state_and_leaves_the_action_as_played():
    env = AUVHuntEnv("B", num_envs=8, seed=0)
    played = make_scripted_policy(env, "pursuit", "straight").policies["hunters"]
    guide = make_scripted_policy(env, "intercept", "straight").policies["hunters"]
    td = env.reset()
    for _ in range(5):  # a few steps in, where pursuit and intercept differ
        td = env.step(make_scripted_policy(env, "pursuit", "straight")(td))["next"]
    out = GuideLabel("hunters", played, guide)(td.clone())
    torch.testing.assert_close(out["hunters", "action"], played(td.clone())["hunters", "action"])
    torch.testing.assert_close(out["hunters", "guide_action"],
                               guide(td.clone())["hunters", "action"])
    assert not torch.allclose(out["hunters", "action"], out["hunters", "guide_action"])


@pytest.mark.parametrize("algo", ["masac", "rcmac", "maddpg"])
def test_imitation_pulls_the_actor_to_the_guide_and_its_weight_falls_to_zero(tmp_path, algo):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=1024",
                      "train.updates_per_batch=8", "train.batch_size=64",
                      f"agent@algo.hunters={algo}", "agent@algo.evader=scripted",
                      "algo.evader.policy=straight",
                      "+train.imitate.hunters={policy:intercept,weight:10,until:0.8}",
                      drop=("algo.evader.num_cells", "train.episodes"))
    trainer = Trainer(cfg)
    hunters = trainer.algos["hunters"]
    trainer.train()
    # the replay holds the guide's action at each stored state
    batch = trainer.buffers["hunters"].sample()
    assert batch["hunters", "guide_action"].shape == batch["hunters", "action"].shape
    rows = [r for r in csv.DictReader((tmp_path / "metrics" / "train.csv").open())
            if r.get("hunters/imitation_mse")]
    mse = [float(r["hunters/imitation_mse"]) for r in rows]
    weights = [float(r["hunters/imitation_weight"]) for r in rows]
    assert min(mse) < 0.7 * mse[0], mse  # the actor moved towards the guide
    assert weights[0] > weights[-1] and weights[0] <= 10
    trainer.counters["frames"] = 820  # past until (0.8 of 1024): the reward alone
    trainer._schedule_imitation()
    assert hunters.imitation_weight == 0.0
    terms = hunters.imitation_terms(batch)
    assert float(terms["loss_imitation"].detach()) == 0.0 and float(terms["imitation_mse"]) > 0


def test_imitation_configs_are_checked(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="weight"):
        TrainConfig(imitate={"hunters": {"weight": -1.0}})
    with pytest.raises(ValueError, match="until"):
        TrainConfig(imitate={"hunters": {"until": 0.0}})
    with pytest.raises(ValueError, match="floor"):
        TrainConfig(imitate={"hunters": {"weight": 1.0, "floor": 2.0}})
    with pytest.raises(ValueError, match="unknown key"):
        TrainConfig(imitate={"hunters": {"polcy": "intercept"}})
    with pytest.raises(ValueError, match="scripted hunters are"):
        Trainer(compose_cfg(tmp_path / "a", "+train.imitate.hunters={policy:straight}"))
    with pytest.raises(ValueError, match="does not learn"):
        Trainer(compose_cfg(tmp_path / "b", "agent@algo.evader=scripted",
                            "+train.imitate.evader={policy:evasive}",
                            drop=("algo.evader.num_cells",)))


def test_imitation_weight_falls_to_its_floor_and_stays(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.max_frames=1000", "train.episodes=100000",
                      "agent@algo.evader=scripted", "algo.evader.policy=straight",
                      "+train.imitate.hunters={policy:intercept,weight:10,until:0.5,floor:2}",
                      drop=("algo.evader.num_cells", "train.episodes"))
    trainer = Trainer(cfg)
    seen = []
    for frames in (0, 250, 500, 750, 1000):
        trainer.counters["frames"] = frames
        trainer._schedule_imitation()
        seen.append(trainer.algos["hunters"].imitation_weight)
    assert seen == pytest.approx([10.0, 6.0, 2.0, 2.0, 2.0])


def _hunters_imitating(tmp_path, imitate_at: str, algo: str = "rcmac"):
    """Hunters (RCMAC or MASAC) trained a little with the intercept as guide, and a
    minibatch."""
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=256",
                      "train.batch_size=64", f"agent@algo.hunters={algo}",
                      f"algo.hunters.imitate_at={imitate_at}", "agent@algo.evader=scripted",
                      "algo.evader.policy=straight",
                      "+train.imitate.hunters={policy:intercept,weight:10,until:0.8}",
                      drop=("algo.evader.num_cells", "train.episodes"))
    trainer = Trainer(cfg)
    trainer.train()
    return trainer.algos["hunters"], trainer.buffers["hunters"].sample()


def _spread_grad(hunters, batch, actor, at: str) -> float:
    """How much of the imitation loss's gradient (``imitate_at=at``) reaches the spread the
    ``actor`` module returns second (RCMAC's log_std, MASAC's scale)."""
    hunters.cfg.imitate_at = at
    seen = []  # the actor's (loc, spread) of the pull's forward pass
    hook = actor.register_forward_hook(lambda m, i, out: seen.append(out))
    try:
        loss = hunters.imitation_terms(batch)["loss_imitation"]
    finally:
        hook.remove()
    (g,) = torch.autograd.grad(loss, seen[-1][1], allow_unused=True)
    return 0.0 if g is None else float(g.abs().sum())


def test_rcmac_imitation_at_rho_draws_pulls_the_actor_where_it_acts_in_training(tmp_path):
    # imitate_at=rho_draw: the pulled action is the actor's mean at a fresh draw of rho, not
    # at rho's mean (the test-time action), and the gradient reaches the actor only
    from rcmac.algorithms.rcmac import RCMACConfig

    with pytest.raises(ValueError, match="imitate_at"):
        RCMACConfig(imitate_at="rho")
    hunters, batch = _hunters_imitating(tmp_path, "rho_draw")
    torch.manual_seed(0)
    drawn = hunters.imitation_action(batch)
    assert not torch.allclose(drawn, hunters.deterministic_action(batch).detach())
    hunters.imitation_weight = 1.0  # past `until` the schedule has it at 0
    hunters._actor.zero_grad(set_to_none=True)
    hunters._competitor.zero_grad(set_to_none=True)
    hunters.imitation_terms(batch)["loss_imitation"].backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in hunters._actor.parameters())
    assert all(p.grad is None for p in hunters._competitor.parameters())


def test_rcmac_imitation_of_its_samples_also_narrows_the_actor(tmp_path):
    # imitate_at=sample: the pulled action is the actor's own draw (at a draw of rho), so the
    # pull's gradient reaches the actor's spread (log_std); at its mean action it does not
    hunters, batch = _hunters_imitating(tmp_path, "sample")
    # two pulls at the same batch differ: each is a fresh draw of the actor
    assert not torch.allclose(hunters.imitation_action(batch), hunters.imitation_action(batch))
    hunters.imitation_weight = 1.0
    assert _spread_grad(hunters, batch, hunters._actor, "sample") > 0
    assert _spread_grad(hunters, batch, hunters._actor, "rho_draw") == 0.0
    assert _spread_grad(hunters, batch, hunters._actor, "rho_mean") == 0.0


def test_masac_imitation_of_its_samples_also_narrows_the_actor(tmp_path):
    # MASAC's imitate_at=sample: the pull scores the actor's own reparameterised draw, so its
    # gradient reaches the actor's spread (scale); at the mean action (the default) it does not
    from rcmac.algorithms.masac import MASACConfig

    with pytest.raises(ValueError, match="imitate_at='rho_draw': one of mean, sample"):
        MASACConfig(imitate_at="rho_draw")
    hunters, batch = _hunters_imitating(tmp_path, "sample", algo="masac")
    assert not torch.allclose(hunters.imitation_action(batch), hunters.imitation_action(batch))
    hunters.imitation_weight = 1.0
    assert _spread_grad(hunters, batch, hunters._actor_net, "sample") > 0
    assert _spread_grad(hunters, batch, hunters._actor_net, "mean") == 0.0
    hunters.cfg.imitate_at = "mean"
    torch.testing.assert_close(hunters.imitation_action(batch),
                               hunters.deterministic_action(batch))


def test_imitation_against_named_opponents_labels_and_pulls_at_their_games_alone(tmp_path):
    # train.imitate.<group>.against: the guide is asked, and the actor pulled, only at the
    # states of the games against the named members of the other group's mixture
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=256",
                      "env.num_envs=8", "+train.play.evader={current:0.5,scripted:{evasive:0.5}}",
                      "+train.imitate.hunters={policy:lookahead,weight:10,until:1.0,"
                      "against:[evasive]}",
                      drop=("train.episodes",))
    trainer = Trainer(cfg)
    seen = []
    step = trainer._step
    trainer._step = lambda batch, step=step: (seen.append(batch.clone()), step(batch))[1]
    trainer.train()
    batch = seen[-1]
    td = trainer._transitions(batch, "hunters")
    evasive = trainer.opponents.groups["evader"].names.index("evasive")
    mine = (batch["evader_member"] == evasive).reshape(-1)
    assert 0 < int(mine.sum()) < mine.numel()  # both kinds of game in the batch
    mask = td["hunters", "guide_mask"][:, 0]
    torch.testing.assert_close(mask, mine.float())
    flat = batch.reshape(-1)
    guide = SCRIPTED_POLICIES["hunters"]["lookahead"].from_env(trainer.env)
    want = guide(flat[mine].select(*guide.in_keys))["hunters", "action"]
    torch.testing.assert_close(td["hunters", "guide_action"][mine], want)
    # the term is the mean over the labelled states: the others' labels do not count
    hunters = trainer.algos["hunters"]
    hunters.imitation_weight = 1.0
    sample = trainer.buffers["hunters"].sample()
    assert sample["hunters", "guide_mask"].sum() > 0
    before = hunters.imitation_terms(sample)["imitation_mse"]
    moved = sample.clone()
    off = moved["hunters", "guide_mask"] == 0
    moved["hunters", "guide_action"][off] = 1.0 - moved["hunters", "guide_action"][off]
    torch.testing.assert_close(hunters.imitation_terms(moved)["imitation_mse"], before)
    a = hunters.imitation_action(sample).detach()
    sq = (a - sample["hunters", "guide_action"]).pow(2).sum(-1)
    m = sample["hunters", "guide_mask"]
    torch.testing.assert_close(before, (sq * m).sum() / m.sum())


def test_imitation_against_is_checked(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="a list of opponent names"):
        TrainConfig(imitate={"hunters": {"against": "evasive"}})
    with pytest.raises(ValueError, match=r"unknown \['evasiv'\].*current, evasive"):
        Trainer(compose_cfg(tmp_path / "a", "+train.play.evader={current:0.5,"
                            "scripted:{evasive:0.5}}",
                            "+train.imitate.hunters={policy:lookahead,against:[evasiv]}"))
    with pytest.raises(ValueError, match="give train.play.evader"):
        Trainer(compose_cfg(tmp_path / "b", "+train.imitate.hunters={policy:lookahead,"
                            "against:[evasive]}"))


def test_evader_sampled_pulls_the_evaders_own_draws_to_its_guide(tmp_path):
    # +preset=evader_sampled (docs/training.md#evader-draws-15): the pull's gradient reaches
    # the evader actor's spread (which keys the preset changes, and only those, is checked on
    # make train's command in tests/test_make_train.py)
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "+preset=evader_sampled", "train.episodes=100000",
                      "train.max_frames=256", "train.batch_size=64",
                      "agent@algo.hunters=scripted", "algo.hunters.policy=intercept",
                      "+train.imitate.evader={policy:evasive,weight:10,until:1.0}",
                      drop=("algo.hunters.num_cells", "train.episodes"))
    trainer = Trainer(cfg)
    trainer.train()
    evader, batch = trainer.algos["evader"], trainer.buffers["evader"].sample()
    assert evader.cfg.imitate_at == "sample"
    evader.imitation_weight = 1.0  # at the end of the budget the schedule has it at 0
    assert not torch.allclose(evader.imitation_action(batch), evader.imitation_action(batch))
    assert _spread_grad(evader, batch, evader._actor, "sample") > 0
    assert _spread_grad(evader, batch, evader._actor, "rho_mean") == 0.0
