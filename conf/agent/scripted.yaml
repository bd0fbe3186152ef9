# A hand-written policy (docs/baselines.md): hunters pursuit | intercept, evader straight | potential
name: scripted
policy: intercept
kwargs: {}
