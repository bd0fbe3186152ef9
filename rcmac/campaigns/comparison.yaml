# The comparison campaign (docs/results.md): RCMAC, MADDPG and MASAC on both sides, each
# with `make train`'s recipe, in A (5 seeds), B and C (3 seeds), and RCMAC's competitor_mode
# ablation in B. The primary budget is the same number of environment frames per run
# (set per scenario below: about what RCMAC reaches in make train's 12 minutes in A, and
# in 30 minutes in C, on one thread of a 2-core CPU; in B the budget +preset=team_sampled was
# measured at); the same-wall-time table is
# read from the policy snapshots every run keeps each minute (docs/results.md#budgets).
#   rcmac-campaign comparison               # run (again: skips finished runs, resumes the rest)
#   rcmac-campaign comparison --status      # where each run stands
#   rcmac-campaign comparison --only a      # one scenario
name: comparison
out: results/comparison
jobs: 2                     # runs at once; each runs on one torch thread
presets: [make_train, hunt, evader_guided]
overrides:
  - train.max_minutes=null  # the frame budget alone ends a run
  - train.num_threads=1
  - train.progress=false
  # its first runs had no mean-action panel (eval.panel_mean_jitter, which make_train's
  # preset now sets): kept off so that every run is the same experiment; cross-play
  # plays the mean actions afterwards (rcmac-crossplay --deterministic --start-jitter 10)
  - eval.panel_mean_jitter=null
algorithms:
  rcmac: {overrides: [algo=rcmac_hunt]}
  maddpg: {overrides: [algo=maddpg, '~algo.hunters.alpha_init', '~algo.evader.alpha_init']}  # (no entropy)
  masac: {overrides: [algo=masac]}
  rcmac_adversarial:
    scenarios: [b]
    overrides: [algo=rcmac_hunt, algo.hunters.competitor_mode=adversarial,
                algo.evader.competitor_mode=adversarial]
scenarios:
  a:
    seeds: [0, 1, 2, 3, 4]
    overrides: [scenario=a, train.max_frames=480000]
  b:
    seeds: [0, 1, 2]
    # the hunters a residual on the scripted intercept, pulled towards it on their own draws,
    # behind the separation shield (docs/training.md#low-entropy-results); its first five runs,
    # with +preset=team at 600,000 frames, are kept in bench/results/campaign/b_team
    presets: [team_sampled]
    overrides: [scenario=b, train.max_frames=480000]
    algorithms:             # MADDPG's actor is deterministic: no draws to pull, no entropy
      maddpg: ['~algo.hunters.imitate_at', '~algo.hunters.target_entropy']
  c:
    seeds: [0, 1, 2]
    presets: [team_sampled]  # the B recipe; its C runs: docs/training.md#low-entropy-results
    overrides: [scenario=c, train.max_frames=400000]
    algorithms:
      maddpg: ['~algo.hunters.imitate_at', '~algo.hunters.target_entropy']
tournament:
  games: 200                # games per pair of runs (an algorithm pair's cell pools seeds x seeds)
  start_jitter: 0.0
