# Both groups learn with RCMAC as the recipe runs it (conf/agent/rcmac_hunt.yaml).
defaults:
  - /agent@hunters: rcmac_hunt
  - /agent@evader: rcmac_hunt
