# rcmac-train: competitive training of both groups (docs/algorithm.md#competitive-training).
# Compose with overrides, e.g.
#   rcmac-train scenario=c algo=rcmac seed=3 train.episodes=200 env.num_envs=64 logger=csv
defaults:
  - config_schema
  - env: default
  - scenario: a
  - algo: rcmac
  - train: default
  - logger: csv
  - _self_

seed: 0
device: cpu
run_dir: ${hydra:runtime.output_dir}

hydra:
  run:
    dir: runs/${now:%Y-%m-%d_%H-%M-%S}_${scenario.name}_${rcmac.pid:}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    name: rcmac-train
    chdir: false
  help:
    app_name: rcmac-train
    template: |-
      rcmac-train: train the hunters and the evader against each other (RCMAC, MADDPG,
      MASAC, scripted or frozen players), then play the test episodes.

      Usage: rcmac-train [GROUP=OPTION ...] [KEY=VALUE ...]
             rcmac-train +preset=make_train agent@algo.evader=scripted
             rcmac-train --multirun algo=rcmac,maddpg seed=0,1,2
             rcmac-train resume=RUN_DIR              (continue a stopped run)
             rcmac-train --cfg job                   (print the composed config)

      Config groups:
        scenario      the game's start and team sizes: a, b, c (the paper's), random
        algo          one algorithm for both teams (algo=rcmac)
        agent         one team's algorithm: agent@algo.hunters=... or agent@algo.evader=...
                      (rcmac, maddpg, masac, scripted, or a plugin)
        env           the game's rules and rewards (env.game.*, env.reward.*, env.num_envs)
        train         the budget and the learning loop (train.episodes, train.max_minutes, ...)
        logger        csv (always written), wandb or tensorboard as well
        preset        ready-made jobs, added with +preset=: make_train, paper, reproduce

      $APP_CONFIG_GROUPS
      Keys without a group: seed, device (cpu | cuda), resume, eval.* (the test episodes).
      Docs: docs/quickstart.md, docs/python.md (the same from Python), docs/sweeps.md.

      == Config ==
      $CONFIG
