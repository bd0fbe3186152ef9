# MADDPG for one group (docs/algorithm.md#baselines): deterministic actors with Gaussian exploration noise,
# centralised critics Q(s, a_i, a_-i), on torchrl's DDPGLoss; with the approximate policies
# of the others (MADDPG Sec. 4.2) standing in for their next actions in the critic's target.
name: maddpg
lr: 3.0e-4
gamma: 0.97
tau: 0.005
exploration_sigma: 0.1
infer_policies: true
inference_entropy: 1.0e-3
num_cells: [256, 256]
activation: relu
share_params: true
grad_clip: 10.0         # gradient-norm limit of every network (null: none)
grad_clip_per_network: {}  # per network, e.g. {actor: 1.0, qvalue: 10.0}
loss_function: l2      # critic regression (torchrl DDPGLoss's default) | smooth_l1
reward_scale: 1.0       # the critics regress on reward * reward_scale (docs/training.md#reward-scale)
n_step: 1               # n-step returns: sum n rewards, bootstrap gamma^n ahead (docs/training.md#n-step)
residual: null          # a scripted player of the group to correct: play clip(its action + residual_scale * the actor's) (docs/training.md#residual)
residual_scale: 0.5      # or one per action component [du, dw, dpsi], 0: keep the scripted action
frozen: false
