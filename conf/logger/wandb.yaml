# wandb, offline by default (no account or network needed); logger.mode=online to sync.
backend: wandb
project: rcmac
entity: null
mode: offline
run_name: null
tags: []
