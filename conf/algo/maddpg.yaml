# MADDPG for both groups. One group alone: agent@algo.evader=<another>
defaults:
  - /agent@hunters: maddpg
  - /agent@evader: maddpg
