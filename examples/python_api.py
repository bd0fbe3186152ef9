# %% [markdown]
# # rcmac from Python: train, load, watch, export
#
# A jupytext "percent" script: run it as it is (`python examples/python_api.py`) or open
# it as a notebook (`jupytext --to notebook examples/python_api.py`). `RCMAC_EXAMPLE_OUT`
# chooses the output folder and `RCMAC_EXAMPLE_TINY=1` shrinks every size to seconds
# (the test suite runs it that way).

# %%
import os
from pathlib import Path

import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

import rcmac

out = Path(os.environ.get("RCMAC_EXAMPLE_OUT", "runs/python_api"))
tiny = os.environ.get("RCMAC_EXAMPLE_TINY") == "1"
size = (["env.num_envs=4", "env.game.max_steps=30", "train.episodes=4",
         "train.steps_per_batch=4", "train.updates_per_batch=1", "train.batch_size=16",
         "train.warmup_frames=16", "eval.episodes=4", "eval.trajectories=1",
         "algo.hunters.num_cells=[32,32]", "algo.evader.num_cells=[32,32]"] if tiny else
        ["env.num_envs=32", "train.max_minutes=2", "train.episodes=100000",
         "eval.episodes=200"])

# %% [markdown]
# ## Train: the same overrides as `rcmac-train`

# %%
run = rcmac.train(["scenario=a", "train.progress=false", *size], run_dir=out / "run")
print(run.run_dir, f"capture rate {run.summary['capture_rate']:.0%}")

# %% [markdown]
# ## Load the policies and play one game of the run's own scenario

# %%
model = rcmac.load(run.run_dir)
env = model.make_env(num_envs=1, seed=0)
with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
    rollout = env.rollout(env.game.max_steps, model.policy)
print("steps played:", rollout.shape[-1], "outcome code:", int(rollout["next", "outcome"][0, -1]))

# %% [markdown]
# ## Test episodes against a scripted evader

# %%
summary = rcmac.evaluate(run.run_dir, episodes=8 if tiny else 200, evader="potential",
                         out_dir=out / "eval_potential")
print({k: summary[k] for k in ("capture_rate", "escape_rate", "timeout_rate")})

# %% [markdown]
# ## Export the hunters for a vehicle (raw states in, actions out)

# %%
exported = rcmac.export(run.run_dir, group="hunters", format="pt2", out=out / "hunters.pt2",
                        check_states=1000)
print(exported.path, "max abs error vs PyTorch:", exported.max_abs_error)
