# RCMAC for one group (docs/algorithm.md#resolved). Table 1 of the paper: lr 3e-4, gamma 0.97.
name: rcmac
lr: 3.0e-4
gamma: 0.97
tau: 0.005
beta: 1.0              # coefficient of log rho - log P
alpha_init: 0.2        # entropy weight (tuned towards target_entropy unless fixed_alpha)
fixed_alpha: false
target_entropy: auto   # -action_dim
loc_penalty: 0.0       # > 0: pull the actor's pre-tanh mean back inside |loc| <= loc_penalty_beyond (docs/algorithm.md#loc-penalty)
loc_penalty_beyond: 2.0
alpha_per_component: false  # true: one alpha per action component, each towards target_entropy / action_dim (docs/algorithm.md#alpha-per-component)
rho_action: fresh      # fresh | buffer: a_i in J_rho
competitor_mode: paper # paper | adversarial
num_cells: [256, 256]
activation: relu
share_params: true     # one network per group (with an agent id) or one per agent
grad_clip: 10.0         # gradient-norm limit of every network (null: none)
grad_clip_per_network: {}  # per network, e.g. {actor: 1.0, qvalue: 10.0}
loss_function: l2      # critic regression: l2 (0.5 (Q - y)^2, eq. 11) | smooth_l1 (Huber)
prior_window: 1024     # fit the prior on the newest 1024 transitions (docs/algorithm.md#resolved); null: the minibatch
prior_weight_decay: 1.0e-4
target_other_action: rho  # a'_-i in the critic target: rho (eq. 12) | buffer (the actual, as MASAC)
actor_other_action: rho   # where J_pi (eq. 15) scores the actor: rho's draw it acts on | buffer (the others' actual a_-i)
actor_conditioned: true  # false: zeros in place of rho's draw at the actor's input (an ablation)
imitate_at: rho_mean     # train.imitate pulls the actor conditioned on rho's mean | rho_draw (a fresh draw, as in training games) | sample (the actor's own draw at a draw of rho)
reward_scale: 1.0       # the critics regress on reward * reward_scale (docs/training.md#reward-scale)
n_step: 1               # n-step returns: sum n rewards, bootstrap gamma^n ahead (docs/training.md#n-step)
residual: null          # a scripted player of the group to correct: play clip(its action + residual_scale * the actor's) (docs/training.md#residual)
residual_scale: 0.5      # or one per action component [du, dw, dpsi], 0: keep the scripted action
frozen: false
