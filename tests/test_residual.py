"""The residual learner (algo.<group>.residual): the action played is the scripted base's
plus the learned correction times residual_scale, clipped to the action box; the learner's
replay holds the correction, the other groups' the action played."""

import pytest
import torch
from tensordict.nn import TensorDictModuleBase

from rcmac.envs import AUVHuntEnv
from rcmac.policies import SCRIPTED_POLICIES, ResidualPolicy, make_scripted_policy, residual_of
from tests.test_training import compose_cfg


class Constant(TensorDictModuleBase):
    """Every hunter plays ``value``."""

    def __init__(self, value):
        super().__init__()
        self.value = torch.as_tensor(value)
        self.in_keys, self.out_keys = [("hunters", "observation")], [("hunters", "action")]

    def forward(self, td):
        obs = td.get(("hunters", "observation"))
        td.set(("hunters", "action"), self.value.expand(*obs.shape[:-1], 3).clone())
        return td


def test_the_action_played_is_the_base_plus_the_scaled_correction_clipped():
    env = AUVHuntEnv("B", num_envs=6, seed=0, start_jitter=20.0)
    td = env.reset()
    base = make_scripted_policy(env, "intercept", "straight").policies["hunters"]
    want_base = base(td.clone())["hunters", "action"]
    r = torch.tensor([0.4, -1.0, 1.0])
    out = ResidualPolicy("hunters", Constant(r), base, scale=0.5)(td.clone())
    torch.testing.assert_close(out["hunters", "action"], (want_base + 0.5 * r).clamp(-1, 1))
    torch.testing.assert_close(out["hunters", "residual"], r.expand_as(want_base))
    # where the sum stayed inside the box, the correction is recovered from the action played
    got = residual_of(out["hunters", "action"], want_base, 0.5)
    inside = (want_base + 0.5 * r).abs() < 1
    torch.testing.assert_close(got[inside], r.expand_as(want_base)[inside])
    with pytest.raises(ValueError, match="must be > 0"):
        ResidualPolicy("hunters", Constant(r), base, scale=0.0)


def test_a_residual_learner_stores_its_correction_and_the_others_see_the_action_played(tmp_path):
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=256",
                      "algo.hunters.residual=intercept", "algo.hunters.residual_scale=0.5")
    trainer = Trainer(cfg)
    assert isinstance(trainer.algos["hunters"].policy, ResidualPolicy)
    seen = []
    step = trainer._step
    trainer._step = lambda batch: (seen.append(batch.clone()), step(batch))[1]
    trainer.train()
    batch = seen[-1]
    played, base = batch["hunters", "action"], batch["hunters", "base_action"]
    stored = trainer._transitions(batch, "hunters")["hunters", "action"]
    torch.testing.assert_close(stored, residual_of(played, base, 0.5).reshape(stored.shape))
    # the learner's games: what it stored is its own output
    inside = (base + 0.5 * batch["hunters", "residual"]).abs() < 1
    torch.testing.assert_close(stored.reshape(played.shape)[inside],
                               batch["hunters", "residual"][inside])
    # the evader's replay: the hunters' action as played
    other = trainer._transitions(batch, "evader")["evader", "other_action"]
    n_h = played.shape[-2]
    hunters_part = other[..., : n_h * 3].reshape(played.shape)
    torch.testing.assert_close(hunters_part, played)


def test_residual_configs_are_checked(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="scripted hunters are"):
        Trainer(compose_cfg(tmp_path / "a", "algo.hunters.residual=straight"))
    with pytest.raises(ValueError, match="residual_scale"):
        Trainer(compose_cfg(tmp_path / "b", "algo.hunters.residual=intercept",
                            "algo.hunters.residual_scale=0"))
    evader = Trainer(compose_cfg(tmp_path / "d", "algo.evader.residual=evasive"))
    assert isinstance(evader.algos["evader"].policy, ResidualPolicy)
    assert not isinstance(evader.algos["hunters"].policy, ResidualPolicy)


def test_an_imitating_residual_learner_is_pulled_towards_the_correction_that_plays_the_guide(
        tmp_path):
    # the guide's label is turned into the correction that plays it: with the base as the
    # guide, r = 0 (the learner is held near the scripted player it corrects)
    from rcmac.training.trainer import Trainer

    for guide, name in (("intercept", "base"), ("pursuit", "other")):
        cfg = compose_cfg(tmp_path / name, "train.episodes=100000", "train.max_frames=256",
                          "algo.hunters.residual=intercept", "algo.hunters.residual_scale=0.5",
                          f"+train.imitate.hunters={{policy:{guide},weight:3.0,floor:1.0}}")
        trainer = Trainer(cfg)
        seen = []
        step = trainer._step
        trainer._step = lambda batch, seen=seen, step=step: (seen.append(batch.clone()),
                                                             step(batch))[1]
        trainer.train()
        batch = seen[-1]
        stored = trainer._transitions(batch, "hunters")["hunters", "guide_action"]
        guide_action = SCRIPTED_POLICIES["hunters"][guide].from_env(trainer.env)(
            batch.clone())["hunters", "action"]
        want = residual_of(guide_action, batch["hunters", "base_action"], 0.5)
        torch.testing.assert_close(stored, want.reshape(stored.shape))
        if guide == "intercept":
            assert stored.abs().max() == 0
        else:
            assert stored.abs().max() > 0.1
        assert trainer.algos["hunters"].imitation_weight == 1.0  # the floor, at the end


def test_an_exported_residual_policy_plays_the_scripted_base_plus_the_correction(tmp_path):
    # the export's input is the vehicles' states: the scripted base reads them as the env does
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from rcmac.algorithms import build_algorithms
    from rcmac.export import VehiclePolicy, load_exported, random_states

    env = AUVHuntEnv("B", num_envs=1)
    cfg = {"num_cells": [32, 32], "residual": None}
    algos = build_algorithms({"hunters": {"name": "masac", **cfg, "residual": "intercept"},
                              "evader": {"name": "masac", **cfg}}, env, "cpu", warm_start=False)
    policy = algos["hunters"].policy
    model = VehiclePolicy(policy, env, "hunters").eval()
    eta, steps = random_states(env, 8, generator=torch.Generator().manual_seed(0))
    batch = torch.export.Dim("batch", min=1)
    path = tmp_path / "hunters.pt2"
    torch.export.save(torch.export.export(model, (eta, steps), strict=False, dynamic_shapes={
        "eta": {0: batch}, "steps": {0: batch}}), str(path))
    eta, steps = random_states(env, 200, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        got = load_exported(path)(eta, torch.zeros_like(steps))
    n = env.n_hunters
    big = AUVHuntEnv("B", num_envs=200, game=env.game)
    td = big.reset(TensorDict({("hunters", "eta"): eta[:, :n], ("evader", "eta"): eta[:, n:]},
                              batch_size=[200]), set_state=True)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        want = policy(td.clone())["hunters", "action"]
    torch.testing.assert_close(got, want, atol=1e-5, rtol=0)
    base = make_scripted_policy(big, "intercept", "straight").policies["hunters"]
    assert not torch.allclose(want, base(td.clone())["hunters", "action"])  # it corrects


def test_the_team_residual_preset_is_the_team_preset_with_the_residual_for_the_guide(tmp_path):
    # +preset=team_residual: the shield of +preset=team, the hunters a residual on the
    # intercept, no imitation (the configuration its results in docs/training.md were run with)
    from omegaconf import OmegaConf

    from rcmac.api import compose

    common = ["algo=rcmac_hunt", "scenario=b", f"run_dir={tmp_path}"]
    new = compose(["+preset=[make_train,hunt,evader_guided,team_residual]", *common])
    old = compose(["+preset=[make_train,hunt,evader_guided,team]", *common,
                   "algo.hunters.residual=intercept", "~train.imitate.hunters"])
    assert OmegaConf.to_container(new) == OmegaConf.to_container(old)
    assert new.env.game.shield_radius == 2.0 and new.algo.hunters.residual == "intercept"
    assert "hunters" not in new.train.imitate


def test_the_team_anchored_preset_adds_the_guide_and_the_right_of_way(tmp_path):
    # +preset=team_anchored: team_residual, the intercept as the residual's guide (+preset=guided),
    # the shield's right of way; nothing else differs
    from omegaconf import OmegaConf

    from rcmac.api import compose

    common = ["algo=rcmac_hunt", "scenario=c", f"run_dir={tmp_path}"]
    new = compose(["+preset=[make_train,hunt,evader_guided,team_anchored]", *common])
    old = compose(["+preset=[make_train,hunt,evader_guided,team_residual]", *common,
                   "+train.imitate.hunters={policy: intercept, weight: 10, until: 0.5, floor: 2}",
                   "env.game.shield_right_of_way=true"])
    assert OmegaConf.to_container(new) == OmegaConf.to_container(old)
    assert new.algo.hunters.residual == "intercept" and new.env.game.shield_radius == 2.0


def test_the_team_sampled_preset_pulls_the_hunters_draws_with_a_low_entropy_target(tmp_path):
    # +preset=team_sampled: team_anchored, the pull on the hunters' own draws and an entropy
    # target of -9 for the hunters; nothing else differs, for RCMAC and MASAC alike
    from omegaconf import OmegaConf

    from rcmac.api import compose

    for algo in ("rcmac_hunt", "masac"):
        common = [f"algo={algo}", "scenario=b", f"run_dir={tmp_path}"]
        new = compose(["+preset=[make_train,hunt,evader_guided,team_sampled]", *common])
        old = compose(["+preset=[make_train,hunt,evader_guided,team_anchored]", *common,
                       "algo.hunters.imitate_at=sample", "algo.hunters.target_entropy=-9.0"])
        assert OmegaConf.to_container(new) == OmegaConf.to_container(old)
        assert new.algo.evader.target_entropy == "auto"


def test_a_scale_per_action_component_keeps_the_base_where_it_is_0(tmp_path):
    from rcmac.training.trainer import Trainer

    env = AUVHuntEnv("B", num_envs=6, seed=0, start_jitter=20.0)
    td = env.reset()
    base = make_scripted_policy(env, "intercept", "straight").policies["hunters"]
    want_base = base(td.clone())["hunters", "action"]
    r = torch.tensor([-1.0, 0.4, 1.0])
    out = ResidualPolicy("hunters", Constant(r), base, scale=[0.0, 0.5, 0.25])(td.clone())
    played = out["hunters", "action"]
    torch.testing.assert_close(played[..., 0], want_base[..., 0])  # forward speed: the base's
    torch.testing.assert_close(played[..., 1:], (want_base[..., 1:] + torch.tensor([0.2, 0.25]))
                               .clamp(-1, 1))
    got = residual_of(played, want_base, torch.tensor([0.0, 0.5, 0.25]))
    assert torch.equal(got[..., 0], torch.zeros_like(got[..., 0]))
    inside = (want_base[..., 1] + 0.2).abs() < 1
    torch.testing.assert_close(got[..., 1][inside], torch.full_like(got[..., 1][inside], 0.4))
    trainer = Trainer(compose_cfg(tmp_path / "a", "algo.hunters.residual=intercept",
                                  "algo.hunters.residual_scale=[0,0.5,0.5]"))
    torch.testing.assert_close(trainer.algos["hunters"].policy.scale,
                               torch.tensor([0.0, 0.5, 0.5]))
    for bad, match in (("[0,0,0]", "at least one > 0"), ("[0.5,-0.1,0.5]", "at least one > 0"),
                       ("[0.5,0.5]", "one number per action component, 3")):
        with pytest.raises(ValueError, match=match):
            Trainer(compose_cfg(tmp_path / f"bad{len(match)}", "algo.hunters.residual=intercept",
                                f"algo.hunters.residual_scale={bad}"))
