# rcmac-eval checkpoint=RUN_DIR_OR_PT episodes=500 [hunters=intercept] [evader=potential]
defaults:
  - eval_schema
  - _self_
hydra:
  run:
    dir: ${oc.env:TMPDIR,/tmp}/rcmac-eval/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    name: rcmac-eval
    chdir: false
  help:
    app_name: rcmac-eval
    template: |-
      rcmac-eval: play test episodes with the policies of a checkpoint (both teams learned,
      or one replaced by a scripted player) and write summary.json, episodes.csv and figures.

      Usage: rcmac-eval checkpoint=RUN_DIR_OR_PT [KEY=VALUE ...]
             rcmac-eval checkpoint=runs/RUN episodes=500 evader=potential
             rcmac-eval checkpoint=runs/RUN video=true          (GIF/MP4 and a 3-D HTML viewer)

      Keys (no config groups):
        checkpoint     a run folder (its final.pt, else latest.pt) or a .pt file
        episodes       test games played side by side (default 500)
        hunters        scripted hunters instead of the learned ones: pursuit | intercept
        evader         scripted evader instead of the learned one: straight | potential | evasive
        deterministic  act with the policies' means (default false: sample, as in training)
        start_jitter   the games' start jitter in m (default: the run's own test games'; with
                       deterministic=true use one > 0, or every game is the same game)
        trajectories   games drawn in trajectories.png (and in the video)
        seed, device   the test games' seed; cpu | cuda
        out_dir        where to write (default RUN/eval_<checkpoint>[_<group>-<scripted>])
        video          also write an animation and an interactive 3-D viewer of the games
        video_format   gif | mp4

      == Config ==
      $CONFIG
