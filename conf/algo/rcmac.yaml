# RCMAC for both groups, as in the paper. One group alone: agent@algo.evader=scripted
defaults:
  - /agent@hunters: rcmac
  - /agent@evader: rcmac
