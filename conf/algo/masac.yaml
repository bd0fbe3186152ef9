# MASAC for both groups. One group alone: agent@algo.evader=<another>
defaults:
  - /agent@hunters: masac
  - /agent@evader: masac
