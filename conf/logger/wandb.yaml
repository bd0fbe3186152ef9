# wandb, offline by default (no account or network needed); logger.mode=online to sync.
backend: wandb
project: rcmac
entity: null
mode: offline
run_name: null
tags: []
group: null           # null: the runs of one --multirun sweep share the sweep folder's name
job_type: train
init_timeout_s: 30.0   # give up on wandb after this long, log CSV only
