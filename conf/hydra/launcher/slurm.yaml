# Runs each job of a --multirun sweep as a SLURM job (hydra-submitit-launcher):
#   rcmac-train --multirun hydra/launcher=slurm hydra.launcher.partition=gpu \
#       algo=rcmac,maddpg,masac scenario=a,b,c seed=0,1,2
# Fill in your cluster's partition/account; each job gets one task. For a GPU per job add
# hydra.launcher.gpus_per_node=1 device=cuda.
defaults:
  - submitit_slurm

timeout_min: 180
nodes: 1
tasks_per_node: 1
cpus_per_task: 2
mem_gb: 8
partition: null
account: null
array_parallelism: 64
setup: []
