"""A scripted guide that labels every state a group meets with its own action as the group
plays; the group's action is left as played. The trainer uses it for a residual learner's
scripted base (docs/training.md#residual), which must be known while the game is played; the
imitation term's labels (docs/training.md#imitation) are computed by the trainer as the
transitions enter the replay, one call per collector batch.

The labels are DAgger's (Ross, Gordon, Bagnell 2011): the guide's action at the states the
learner's own games reach, not only at the guide's, so the learner is taught what to do
where its mistakes take it.
"""

from __future__ import annotations

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class GuideLabel(TensorDictModuleBase):
    """``policy`` plays; ``guide``'s action at the same state goes to ``(group, label)``
    (``guide_action`` for imitation; ``base_action`` for a residual learner's scripted base,
    :mod:`rcmac.policies.residual`)."""

    def __init__(self, group: str, policy: TensorDictModuleBase, guide: TensorDictModuleBase,
                 label: str = "guide_action"):
        super().__init__()
        self.group, self.policy, self.guide = group, policy, guide
        self.action_key = (group, "action")
        self.label_key = (group, label)
        self.in_keys = list(dict.fromkeys([*policy.in_keys, *guide.in_keys]))
        self.out_keys = list(dict.fromkeys([*policy.out_keys, self.label_key]))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        label = self.guide(tensordict.clone(False)).get(self.action_key)
        out = self.policy(tensordict)
        out.set(self.label_key, label)
        return out
