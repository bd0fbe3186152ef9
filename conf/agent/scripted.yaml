# A hand-written policy (docs/baselines.md): hunters pursuit | intercept (default intercept),
# evader straight | potential (default straight)
name: scripted
policy: null
kwargs: {}
