# MASAC for one group (docs/algorithm.md#baselines): SAC with centralised twin critics Q(s, a_i, a_-i), on
# torchrl's SACLoss; RCMAC without the competitor model and the prior (the ablation).
name: masac
lr: 3.0e-4
gamma: 0.97
tau: 0.005
alpha_init: 0.2
fixed_alpha: false
target_entropy: auto   # -action_dim
loc_penalty: 0.0       # > 0: pull the actor's pre-tanh mean back inside |loc| <= loc_penalty_beyond (docs/algorithm.md#loc-penalty)
loc_penalty_beyond: 2.0
num_cells: [256, 256]
activation: relu
share_params: true
grad_clip: 10.0         # gradient-norm limit of every network (null: none)
grad_clip_per_network: {}  # per network, e.g. {actor: 1.0, qvalue: 10.0}
loss_function: smooth_l1  # critic regression (torchrl SACLoss's default) | l2
reward_scale: 1.0       # the critics regress on reward * reward_scale (docs/training.md#reward-scale)
n_step: 1               # n-step returns: sum n rewards, bootstrap gamma^n ahead (docs/training.md#n-step)
residual: null          # a scripted player of the group to correct: play clip(its action + residual_scale * the actor's) (docs/training.md#residual)
residual_scale: 0.5      # or one per action component [du, dw, dpsi], 0: keep the scripted action
imitate_at: mean         # train.imitate pulls the actor's mean action | sample (its own draw, as in training games)
frozen: false
