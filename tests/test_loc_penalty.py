"""``algo.<group>.loc_penalty``: a pull on the actor's pre-tanh mean back inside
``|loc| <= loc_penalty_beyond`` (docs/algorithm.md#loc-penalty), for RCMAC and MASAC."""

from __future__ import annotations

import pytest
import torch

from tests.test_training import compose_cfg


def _hunters(tmp_path, algo: str, *overrides: str):
    """Hunters (RCMAC or MASAC) trained a little against the straight evader, and a minibatch."""
    from rcmac.training.trainer import Trainer

    cfg = compose_cfg(tmp_path, "train.episodes=100000", "train.max_frames=256",
                      "train.batch_size=64", f"agent@algo.hunters={algo}",
                      "agent@algo.evader=scripted", "algo.evader.policy=straight", *overrides,
                      drop=("algo.evader.num_cells", "train.episodes"))
    trainer = Trainer(cfg)
    trainer.train()
    return trainer.algos["hunters"], trainer.buffers["hunters"].sample()


def _actor(hunters):
    return getattr(hunters, "_actor", None) or hunters._actor_net


def _saturate_heading(hunters, by: float = 8.0) -> None:
    """Push the actor's heading ``loc`` (the last of its 3 action components) far into the
    tanh's flat part: a hunter turning hard one way whatever it sees."""
    last_bias = [p for n, p in _actor(hunters).named_parameters() if n.endswith("bias")][-1]
    with torch.no_grad():
        last_bias.view(-1, last_bias.shape[-1])[..., 2] += by


def test_loc_penalty_is_checked():
    from rcmac.algorithms.masac import MASACConfig
    from rcmac.algorithms.rcmac import RCMACConfig

    with pytest.raises(ValueError, match="loc_penalty=-1.0: must be >= 0"):
        RCMACConfig(loc_penalty=-1.0)
    with pytest.raises(ValueError, match="loc_penalty_beyond=-0.5"):
        MASACConfig(loc_penalty=1.0, loc_penalty_beyond=-0.5)


@pytest.mark.parametrize("algo", ["rcmac", "masac"])
def test_loc_penalty_is_the_squared_excess_and_reaches_the_actor_only(tmp_path, algo):
    hunters, batch = _hunters(tmp_path, algo, "algo.hunters.loc_penalty=0.5",
                              "algo.hunters.loc_penalty_beyond=1.5")
    _saturate_heading(hunters)
    torch.manual_seed(0)
    loc = hunters.actor_loc(batch).detach()
    torch.manual_seed(0)
    terms = hunters.loc_terms(batch)
    excess = (loc.abs() - 1.5).clamp_min(0)
    torch.testing.assert_close(terms["loss_loc"].detach(), 0.5 * excess.pow(2).sum(-1).mean())
    assert float(terms["loc_beyond"]) == pytest.approx(float((excess > 0).float().mean()))
    assert float(terms["loc_beyond"]) >= 1 / 3  # every heading component is beyond
    for p in hunters.parameters():
        p.grad = None
    terms["loss_loc"].backward()
    actor_params = {id(p) for p in _actor(hunters).parameters()}
    moved = {id(p) for p in hunters.parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    assert moved and moved <= actor_params
    hunters.cfg.loc_penalty = 0.0  # off: no term at all
    assert hunters.loc_terms(batch) == {}


@pytest.mark.parametrize("algo", ["rcmac", "masac"])
def test_loc_penalty_brings_a_saturated_heading_back_and_none_leaves_it(tmp_path, algo):
    # the same hunters, the heading held at a full turn (|loc| ~8): a few updates with the
    # penalty bring it back near the bound; without it, it stays where tanh is flat
    # (the entropy weight near 0, as the recipe's falls: the tanh Jacobian in log pi pulls a
    # saturated loc back by 2 alpha of its own; a larger learning rate keeps the test short;
    # the run without the penalty goes first, so its Adam state cannot help the second)
    hunters, batch = _hunters(tmp_path, algo, "algo.hunters.loc_penalty=1.0",
                              "algo.hunters.lr=3e-3", "algo.hunters.alpha_init=1e-6",
                              "algo.hunters.fixed_alpha=true")
    state = {k: v.clone() for k, v in hunters.state_dict().items()}
    headings = {}
    for weight in (0.0, 1.0):
        hunters.load_state_dict(state)
        _saturate_heading(hunters)
        hunters.cfg.loc_penalty = weight
        for _ in range(150):
            hunters.update(batch.clone())
        headings[weight] = float(hunters.actor_loc(batch).detach()[..., 2].abs().median())
    assert headings[0.0] > 5.0
    assert headings[1.0] < 3.0
