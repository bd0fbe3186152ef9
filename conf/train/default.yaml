episodes: 2000
max_frames: null
max_minutes: null
steps_per_batch: 8
updates_per_batch: 8
batch_size: 256
buffer_size: 100000
warmup_frames: 2048
checkpoint_every_min: 2.0      # checkpoints/ckpt_<batch>.pt on this interval (null: none)
checkpoint_every_batches: null # ... or every this many collected batches
keep_checkpoints: 3            # newest interval checkpoints kept
checkpoint_buffers: true       # replay contents in checkpoints (exact resume)
log_every_batches: 10
progress: true
num_threads: null
stop_capture_rate: null     # stop when the last capture_window episodes' capture rate reaches this
capture_window: 200
# opponents and schedules (docs/training.md#opponents)
play: {}                    # per group: {current, pool, scripted: {name: share}}, drawn per game
snapshot_every_min: null    # policy snapshots (snapshots/, the opponents' pool) on this interval
snapshot_every_batches: null
pool_size: 10               # the newest snapshots a pool draws from
group_updates: {}           # per group updates per batch (default updates_per_batch)
freeze: {}                  # per group: stop learning once this share of the budget is used
learn_from: {}              # per group: start learning once this share of the budget is used
alternate: {}               # {period, start, until, order}: the teams take turns learning
jump_start: {}              # per group: {policy, steps, until}: a scripted guide's first steps
imitate: {}                 # per group: {policy, weight, until}: the actor imitates a scripted guide
self_imitate: {}            # per group: {weight, size, against}: the actor imitates its own play in the games it won (docs/training.md#self-imitation)
lr_decay: {}                # per group: {start, to}: its learning rates fall from start (a budget share) to to x lr
anchor: {}                  # per group: {weight, margin, hold}: the actor pulled towards its best policy by the panel (best.pt)
curriculum: {}              # per game parameter: {start, until} (docs/training.md#curriculum)
# the fixed-opponent panel during training (docs/training.md#the-panel)
panel_every_min: null
panel_every_batches: null   # ... or every this many collected batches (the same frames apart under any load)
panel_episodes: 50          # games per scripted opponent and start
panel_jitters: [0.0, 10.0]
panel_at_end: true          # with a panel during training, one more after the last batch: best.pt may be the final policy
