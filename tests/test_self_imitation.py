"""Self-imitation (train.self_imitate): the steps of the games a group won are kept as the
games end (only those against the named opponents with ``against``), every minibatch of
the group gets a draw of them, the actor's loss pulls its action towards the played one,
the memory survives a resume, and bad configs are named."""

import csv

import pytest
import torch
from tensordict import TensorDict

from rcmac.envs import Outcome
from rcmac.training.config import SelfImitateConfig
from rcmac.training.self_imitation import WonGames
from tests.test_training import compose_cfg

CAPTURED, TIMEOUT, RUNNING = int(Outcome.CAPTURED), int(Outcome.TIMEOUT), int(Outcome.RUNNING)


def _batch(t0: int, outcomes, members) -> TensorDict:
    """A ``[3 games, 4 steps]`` collector batch of the hunters (one hunter): each step's
    observation is ``100 * game + t0 + step``, its action the same over 1000; ``outcomes``
    ``[3, 4]`` (RUNNING where the game goes on) and the evader's member per game and step."""
    games, steps = 3, 4
    code = (100 * torch.arange(games)[:, None] + t0 + torch.arange(steps)[None]).float()
    outcome = torch.tensor(outcomes)
    return TensorDict({
        "hunters": TensorDict({"observation": code[..., None, None].expand(games, steps, 1, 2),
                               "action": (code / 1000)[..., None, None].expand(games, steps, 1, 3)},
                              [games, steps, 1]),
        "evader_member": torch.tensor(members),
        "next": TensorDict({"done": (outcome != RUNNING)[..., None],
                            "outcome": outcome[..., None]}, [games, steps]),
    }, [games, steps])


def _kept(memory: WonGames) -> list[int]:
    return [int(v) for v in memory.observation[:len(memory), 0, 0]]


def test_won_games_are_kept_whole_when_they_end_and_only_against_the_named_members():
    memory = WonGames("hunters", 3, 20, (1, 2), (1, 3), size=100,
                      games=("evader", torch.tensor([2])))
    R, C, T = RUNNING, CAPTURED, TIMEOUT
    # game 0: caught at its 2nd step against member 2 (kept), then a new game begins;
    # game 1 times out (not a win); game 2 goes on
    memory.record(_batch(0, [[R, C, R, R], [R, R, R, T], [R, R, R, R]],
                         [[2, 2, 2, 2], [2, 2, 2, 2], [0, 0, 0, 0]]))
    assert _kept(memory) == [0, 1] and memory.won_games == 1
    assert memory.ready  # (min_games 1)
    # game 0's second game, caught against member 2 across the two batches: its 4 steps;
    # game 2 caught against member 0, not named: not kept
    memory.record(_batch(4, [[R, C, R, R], [R, R, R, R], [C, R, R, R]],
                         [[2, 2, 2, 2], [2, 2, 2, 2], [0, 0, 0, 0]]))
    assert _kept(memory) == [0, 1, 2, 3, 4, 5] and memory.won_games == 2
    torch.testing.assert_close(memory.action[:6, 0, 0], memory.observation[:6, 0, 0] / 1000)
    # every game counts without `against`
    every = WonGames("hunters", 3, 20, (1, 2), (1, 3), size=100)
    every.record(_batch(0, [[R, C, R, R], [R, R, R, R], [C, R, R, R]], [[0] * 4] * 3))
    assert sorted(_kept(every)) == [0, 1, 200]


def test_the_pull_waits_for_min_games(tmp_path):
    from rcmac.training.trainer import Trainer

    R, C = RUNNING, CAPTURED
    memory = WonGames("hunters", 3, 20, (1, 2), (1, 3), size=100, min_games=2)
    memory.record(_batch(0, [[R, C, R, R], [R, R, R, R], [R, R, R, R]], [[0] * 4] * 3))
    assert len(memory) == 2 and not memory.ready
    memory.record(_batch(4, [[R, R, R, R], [C, R, R, R], [R, R, R, R]], [[0] * 4] * 3))
    assert memory.ready
    # in training: no pull (and no term in train.csv) before that many won games
    overrides = [o for o in ALWAYS_CAUGHT if not o.startswith("+train.self_imitate")]
    trainer = Trainer(compose_cfg(tmp_path, *overrides,
                                  "+train.self_imitate.hunters={min_games: 100000}",
                                  drop=("train.episodes",)))
    trainer.train()
    assert trainer._won["hunters"].won_games > 0 and not trainer._won["hunters"].ready
    header = (tmp_path / "metrics" / "train.csv").read_text().splitlines()[0]
    assert "hunters/self_imitation_games" in header
    assert "hunters/self_imitation_mse" not in header


def test_the_memory_keeps_the_newest_steps_and_a_state_continues_it():
    R, C = RUNNING, CAPTURED
    memory = WonGames("hunters", 3, 20, (1, 2), (1, 3), size=3)
    memory.record(_batch(0, [[R, R, R, C], [R, R, R, R], [R, R, R, R]], [[0] * 4] * 3))
    assert _kept(memory) == [1, 2, 3]  # a game longer than the memory: its last steps
    again = WonGames("hunters", 3, 20, (1, 2), (1, 3), size=3)
    again.load_state_dict(memory.state_dict())
    nxt = _batch(4, [[C, R, R, R], [C, R, R, R], [R, R, R, R]], [[0] * 4] * 3)
    memory.record(nxt)
    again.record(nxt)
    # game 0's new one-step game, then game 1's five steps of which the last 3 fit: a ring,
    # the oldest overwritten
    assert _kept(again) == _kept(memory) == [104, 102, 103]
    torch.manual_seed(0)
    a = memory.sample(5)
    torch.manual_seed(0)
    b = again.sample(5)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_self_imitate_configs_are_checked(tmp_path):
    from rcmac.training.trainer import Trainer

    with pytest.raises(ValueError, match="weight=0"):
        SelfImitateConfig(weight=0.0)
    with pytest.raises(ValueError, match="size=0"):
        SelfImitateConfig(size=0)
    with pytest.raises(ValueError, match="min_games=0"):
        SelfImitateConfig(min_games=0)
    with pytest.raises(ValueError, match="against='evasive'"):
        SelfImitateConfig(against="evasive")
    with pytest.raises(ValueError, match="does not learn"):
        Trainer(compose_cfg(tmp_path / "a", "agent@algo.evader=scripted",
                            "algo.evader.policy=straight",
                            "+train.self_imitate.evader={weight: 1.0}",
                            drop=("algo.evader.num_cells",)))
    with pytest.raises(ValueError, match=r"train.self_imitate.hunters.against=\['evasive'\]"):
        Trainer(compose_cfg(tmp_path / "b", "+train.play.evader={current: 0.5, scripted: "
                            "{straight: 0.5}}",
                            "+train.self_imitate.hunters={against: [evasive]}"))


ALWAYS_CAUGHT = ("scenario=a", "env.game.capture_rule=contact",
                 "env.game.capture_ring_radius=500", "env.game.capture_contact_radius=500",
                 # (every game caught at its first step)
                 "+train.play.evader={current: 0.5, scripted: {straight: 0.5}}",
                 "+train.self_imitate.hunters={weight: 3.0, against: [straight]}",
                 "train.episodes=100000", "train.max_frames=256",
                 "train.checkpoint_every_min=null", "train.checkpoint_every_batches=4")


@pytest.mark.parametrize("algo", ["rcmac", "masac"])
def test_the_won_games_pull_the_actor_towards_its_played_actions(tmp_path, algo):
    from rcmac.training.trainer import Trainer

    trainer = Trainer(compose_cfg(tmp_path, *ALWAYS_CAUGHT, f"agent@algo.hunters={algo}",
                                  drop=("train.episodes",)))
    trainer.train()
    hunters, memory = trainer.algos["hunters"], trainer._won["hunters"]
    # about half the games are against the straight evader, every game a capture
    assert 0 < memory.won_games < trainer.counters["episodes"]
    rows = [r for r in csv.DictReader((tmp_path / "metrics" / "train.csv").open())
            if r.get("hunters/self_imitation_mse")]
    assert rows and float(rows[-1]["hunters/self_imitation_games"]) > 0
    assert float(rows[-1]["hunters/loss_self_imitation"]) == pytest.approx(
        3.0 * float(rows[-1]["hunters/self_imitation_mse"]), rel=1e-5)
    batch = trainer.buffers["hunters"].sample()
    memory.label(batch)
    obs, played = batch.get(("hunters", "self_observation")), batch.get(("hunters", "self_action"))
    terms = hunters.imitation_terms(batch)
    kept = TensorDict({"hunters": TensorDict({"observation": obs}, obs.shape[:-1])}, obs.shape[:1])
    want = (hunters.imitation_action(kept).detach() - played).pow(2).sum(-1).mean()
    torch.testing.assert_close(terms["self_imitation_mse"], want)
    for p in hunters.parameters():
        p.grad = None
    terms["loss_self_imitation"].backward()
    actor = getattr(hunters, "_actor", None) or hunters._actor_net
    moved = {id(p) for p in hunters.parameters() if p.grad is not None and p.grad.abs().sum() > 0}
    assert moved and moved <= {id(p) for p in actor.parameters()}
    # the evader has no such term
    assert "loss_self_imitation" not in trainer.algos["evader"].imitation_terms(
        trainer.buffers["evader"].sample())


def test_the_memory_survives_a_resume(tmp_path):
    from rcmac.checkpoint import load_resumable
    from rcmac.training.trainer import Trainer

    trainer = Trainer(compose_cfg(tmp_path, *ALWAYS_CAUGHT, drop=("train.episodes",)))
    trainer.train()
    saved = trainer._won["hunters"]
    trainer.release_run_dir()
    again = Trainer(compose_cfg(tmp_path, *ALWAYS_CAUGHT, "train.max_frames=512",
                                drop=("train.episodes",)), resume=load_resumable(tmp_path))
    kept = again._won["hunters"]
    assert kept.won_games == saved.won_games and len(kept) == len(saved)
    torch.testing.assert_close(kept.observation[:len(kept)], saved.observation[:len(saved)])
    again.train()
    assert again._won["hunters"].won_games > saved.won_games
