# rcmac-export checkpoint=RUN_DIR_OR_PT group=hunters|evader format=onnx|pt2 [out=PATH]
defaults:
  - export_schema
  - _self_
hydra:
  run:
    dir: ${oc.env:TMPDIR,/tmp}/rcmac-export/${now:%Y-%m-%d_%H-%M-%S}
  output_subdir: null
  job:
    chdir: false
