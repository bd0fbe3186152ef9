"""The package as a user gets it: sdist and wheel built from the tracked files, installed
into a fresh venv (with the extras), and every command run from an empty folder."""

import json
import os
import shutil
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def _run(cmd, cwd, env=None, timeout=1200):
    out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout,
                         env=env)
    assert out.returncode == 0, f"{cmd}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out


def test_wheel_installs_and_trains_evaluates_exports_and_renders(tmp_path):
    src = tmp_path / "src"
    files = _run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                 ROOT).stdout.split()
    for f in files:  # a clean checkout: tracked (and new, unignored) files only
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    dist = tmp_path / "dist"
    # sdist, then the wheel built from that sdist
    _run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(src)],
         src)
    wheel = next(dist.glob("rcmac-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for needed in ("rcmac/conf/config.yaml", "rcmac/conf/eval.yaml", "rcmac/conf/export.yaml",
                   "rcmac/conf/preset/make_train.yaml", "rcmac/py.typed",
                   "rcmac/campaigns/comparison.yaml"):
        assert needed in names, needed
    assert any(n.endswith("licenses/LICENSE") for n in names)
    sdist = tarfile.open(next(dist.glob("rcmac-*.tar.gz"))).getnames()
    assert any(n.endswith("conf/agent/rcmac.yaml") for n in sdist)

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], tmp_path)
    bin_ = venv / "bin"
    _run([str(bin_ / "pip"), "install", "--quiet", f"{wheel}[export,video]"], tmp_path)

    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(OMP_NUM_THREADS="1", PYTHONWARNINGS="ignore")
    where = _run([str(bin_ / "python"), "-c", "import rcmac, rcmac.resources as r; "
                  "print(rcmac.__file__); print(r.conf_dir())"], work, env).stdout.split()
    assert where[0].startswith(str(venv)) and where[1].startswith(str(venv))

    train = _run([str(bin_ / "rcmac-train"), "scenario=b", "env.num_envs=4",
                  "env.game.max_steps=30", "train.episodes=4", "train.steps_per_batch=4",
                  "train.updates_per_batch=1", "train.batch_size=16", "train.warmup_frames=16",
                  "train.progress=false", "eval.episodes=4", "eval.trajectories=1",
                  "algo.hunters.num_cells=[32,32]", "algo.evader.num_cells=[32,32]",
                  "hydra.run.dir=run"], work, env)
    assert "capture rate over 4 test episodes" in train.stdout
    run = work / "run"
    assert (run / "checkpoints" / "final.pt").exists()
    assert json.loads((run / "eval" / "summary.json").read_text())["episodes"] == 4

    _run([str(bin_ / "rcmac-eval"), "checkpoint=run", "episodes=2", "trajectories=1",
          "video=true", "evader=potential", "out_dir=ev"], work, env)
    s = json.loads((work / "ev" / "summary.json").read_text())
    assert Path(s["video"]).exists() and Path(s["viewer"]).exists()

    exp = _run([str(bin_ / "rcmac-export"), "checkpoint=run", "group=hunters",
                "format=onnx", "out=hunters.onnx"], work, env)
    assert "max abs error" in exp.stdout and (work / "hunters.onnx").exists()

    bad = subprocess.run([str(bin_ / "rcmac-train"), "train.batch_size=0"], cwd=work,
                         capture_output=True, text=True, env=env, timeout=600)
    assert bad.returncode == 2 and "train.batch_size" in bad.stderr

    helps = {c: _run([str(bin_ / c), "--help"], work, env).stdout
             for c in ("rcmac-train", "rcmac-eval", "rcmac-export")}
    assert all(h.startswith(f"{c}: ") for c, h in helps.items())
    _run([str(bin_ / "rcmac-report"), str(work), "--out", str(work / "report")], work, env)
    status = _run([str(bin_ / "rcmac-campaign"), "comparison", "--status"], work, env).stdout
    assert "36 to do of 36 runs" in status  # the shipped campaign file, found by its name
