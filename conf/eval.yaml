# rcmac-eval checkpoint=RUN_DIR_OR_PT episodes=500 [hunters=intercept] [evader=potential]
defaults:
  - eval_schema
  - _self_
hydra:
  run:
    dir: ${oc.env:TMPDIR,/tmp}/rcmac-eval/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
