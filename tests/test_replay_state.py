"""A checkpoint's replay holds the stored transitions, not the whole capacity, and puts
back a buffer that samples and writes exactly as the one saved (docs/reliability.md)."""

import shutil

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from rcmac.checkpoint import load_checkpoint, load_resumable
from rcmac.training.replay import buffer_state, load_buffer_state, make_buffer
from rcmac.training.trainer import Trainer
from tests.test_training import compose_cfg


def _rows(n: int, start: int = 0) -> TensorDict:
    x = torch.arange(start, start + n, dtype=torch.float32)
    return TensorDict({"g": TensorDict({"observation": x[:, None, None].expand(n, 2, 5)},
                                       [n, 2]), "state": x[:, None].expand(n, 3)}, [n])


def _same_future(a, b):
    """Both buffers draw the same batches and write at the same place from here on."""
    for _ in range(3):
        assert torch.equal(a.sample()["state"], b.sample()["state"])
        a.extend(_rows(7, 1000)), b.extend(_rows(7, 1000))
        assert len(a) == len(b) and a.write_count == b.write_count


def test_buffer_state_keeps_the_fill_and_continues_identically(tmp_path):
    big = make_buffer(100_000, 8, generator=torch.Generator().manual_seed(0))
    big.extend(_rows(160))
    state = buffer_state(big)
    rows = state["_storage"]["_storage"]
    assert all(v.shape[0] == 160 for v in rows.values() if torch.is_tensor(v))
    torch.save(state, tmp_path / "small.pt")
    torch.save(big.state_dict(), tmp_path / "full.pt")  # what older checkpoints hold
    small, full = (tmp_path / "small.pt").stat().st_size, (tmp_path / "full.pt").stat().st_size
    assert small < full / 100, (small, full)
    for path in ("small.pt", "full.pt"):  # both load, and continue as the original does
        loaded = torch.load(tmp_path / path, weights_only=False)
        gen_b = torch.Generator().manual_seed(1)
        b = make_buffer(100_000, 8, generator=gen_b)
        load_buffer_state(b, loaded)
        a = make_buffer(100_000, 8, generator=torch.Generator().manual_seed(1))
        a.load_state_dict(big.state_dict())
        assert len(b) == 160 and len(b.storage._storage) == 100_000
        _same_future(a, b)
    # a wrapped (full) buffer is saved whole, its cursor kept
    ring = make_buffer(50, 8)
    ring.extend(_rows(70))
    state = buffer_state(ring)
    assert state["_storage"]["_storage"]["state"].shape[0] == 50
    again = make_buffer(50, 8)
    load_buffer_state(again, state)
    assert again.write_count == 70
    assert torch.equal(again.storage[:]["state"], ring.storage[:]["state"])


@pytest.mark.parametrize("n_step", [[], ["algo.hunters.n_step=3", "agent@algo.evader=masac",
                                           "algo.evader.n_step=2"]], ids=["1-step", "n-step"])
def test_checkpoint_size_follows_the_fill_and_resume_is_identical(tmp_path, n_step):
    args = ["train.buffer_size=100000", "train.episodes=100000", "train.max_frames=192",
            "train.checkpoint_every_batches=6", "train.checkpoint_every_min=null",
            "train.num_threads=1", "env.game.max_steps=20", *n_step]
    whole = tmp_path / "whole"
    Trainer(compose_cfg(whole, *args)).train()
    ckpt = whole / "checkpoints" / "ckpt_00000006.pt"
    size = ckpt.stat().st_size
    assert size < 5e6, f"{size / 1e6:.1f} MB for {6 * 16} stored transitions"
    # resume a copy from that checkpoint: the same run, bit for bit
    part = tmp_path / "part"
    shutil.copytree(whole, part)
    for p in part.glob("checkpoints/*.pt"):
        if p.name != ckpt.name:
            p.unlink()
    state = load_resumable(part / "checkpoints" / ckpt.name)
    Trainer(OmegaConf.create(state["config"]), run_dir=part, resume=state).train()
    a = load_checkpoint(whole / "checkpoints" / "final.pt")
    b = load_checkpoint(part / "checkpoints" / "final.pt")
    assert a["counters"] == b["counters"]
    for g in a["algorithms"]:
        for k, v in a["algorithms"][g].items():
            assert torch.equal(v, b["algorithms"][g][k]), (g, k)
    assert (whole / "metrics" / "episodes.csv").read_text() == \
        (part / "metrics" / "episodes.csv").read_text()
