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
