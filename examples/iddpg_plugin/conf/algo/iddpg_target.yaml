# Both groups play IDDPG, named by its class (no installed entry point needed):
#   PYTHONPATH=examples/iddpg_plugin rcmac-train \
#       'hydra.searchpath=[file://examples/iddpg_plugin/conf]' algo=iddpg_target
hunters:
  _target_: rcmac_iddpg.IDDPG
  lr: 3.0e-4
evader:
  _target_: rcmac_iddpg.IDDPG
  lr: 3.0e-4
