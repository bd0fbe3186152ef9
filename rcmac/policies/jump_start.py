"""Jump-start (JSRL, Uchendu et al. 2023): a guide policy plays the first steps of each game,
the learner the rest, so that early games reach states worth learning from (captures) that
the untrained learner would not; the guided stretch shrinks to nothing over training.

Each game draws its own guided horizon at its start, uniform in ``[0, horizon_max]``
(some games are the learner's from the first step); the trainer lowers ``horizon_max``.
Keys the learner writes beside the action (RCMAC's ``â_-i``) are kept for every step.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class JumpStart(TensorDictModuleBase):
    """``guide`` acts while a game's step count is below its horizon, ``learner`` after."""

    def __init__(self, group: str, learner: TensorDictModuleBase, guide: TensorDictModuleBase,
                 *, num_envs: int, horizon_max: int = 0,
                 generator: torch.Generator | None = None, device=None):
        super().__init__()
        self.group, self.learner, self.guide = group, learner, guide
        self.action_key = (group, "action")
        self.in_keys = list(dict.fromkeys(["step_count", *learner.in_keys, *guide.in_keys]))
        self.out_keys = list(dict.fromkeys([*learner.out_keys, self.action_key]))
        self.horizon_max = int(horizon_max)
        self.generator = generator
        self.register_buffer("horizon", torch.zeros(num_envs, dtype=torch.long, device=device))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        steps = tensordict.get("step_count").reshape(-1)
        start = steps == 0
        if bool(start.any()):
            gen_device = self.generator.device if self.generator is not None else "cpu"
            drawn = torch.randint(self.horizon_max + 1, steps.shape, generator=self.generator,
                                  device=gen_device).to(self.horizon.device)
            self.horizon = torch.where(start, drawn, self.horizon)
        guided = steps < self.horizon
        if not bool(guided.any()):
            return self.learner(tensordict)
        guide_action = self.guide(tensordict.clone(False)).get(self.action_key)
        out = self.learner(tensordict)
        mask = guided.view(-1, *([1] * (guide_action.dim() - 1)))
        out.set(self.action_key, torch.where(mask, guide_action, out.get(self.action_key)))
        return out
