# rcmac-export checkpoint=RUN_DIR_OR_PT group=hunters|evader format=onnx|pt2 [out=PATH]
defaults:
  - export_schema
  - _self_
hydra:
  run:
    dir: ${oc.env:TMPDIR,/tmp}/rcmac-export/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    name: rcmac-export
    chdir: false
  help:
    app_name: rcmac-export
    template: |-
      rcmac-export: one team's trained policy as a self-contained model for a vehicle:
      raw vehicle states (and the step count) in, the team's actions out, deterministic
      (docs/deploy.md).

      Usage: rcmac-export checkpoint=RUN_DIR_OR_PT group=hunters format=onnx out=hunters.onnx

      Keys (no config groups):
        checkpoint     a run folder (its final.pt, else latest.pt) or a .pt file
        group          hunters | evader
        format         onnx (ONNX Runtime; pip install 'rcmac[export]') | pt2 (torch.export)
        out            the model file (default RUN/<group>.<format>); the layout goes
                       beside it in <out>.json
        check_states   random game states the export is checked on against PyTorch
        seed           their seed

      == Config ==
      $CONFIG
