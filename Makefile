# rcmac: `make train` and `make test` set everything up on a fresh clone.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install train demo test test-slow lint bench bench-capture bench-hunt bench-cuda reproduce reproduce-paper report clean

install: $(STAMP)

# Re-running is a no-op until pyproject.toml changes. No pip cache: the venv is the only copy
# of what is installed, so a clean clone needs the least disk.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --no-cache-dir -e '.[dev,all]'
	@touch $(STAMP)

# RCMAC on both sides in scenario A with the training recipe (15 min of training), then
# 500 test episodes and the fixed-opponent panel (every scripted opponent, 500 games per cell)
# for final.pt and best.pt. The paper's rewards at make_train's size (12 min): rcmac-train +preset=make_train
# RECIPE is written once here; bench-hunt's self-play runs it too (docs/training.md#the-recipe).
RECIPE := '+preset=[make_train,hunt,evader_guided,multistep,evader_sampled]' algo=rcmac_hunt
train: install
	$(VENV)/bin/rcmac-train $(RECIPE) train.max_minutes=15

demo: install
	$(VENV)/bin/rcmac-demo

test: install
	$(PY) -m pytest -q -n 2

test-slow: install
	$(PY) -m pytest -q -m slow

lint: install
	$(VENV)/bin/ruff check .

# Throughput benchmarks on an idle machine (about 30 min on 2 cores); JSON in bench/results/,
# summarised in docs/performance.md (`python bench/tables.py` prints the tables).
bench: install
	$(PY) bench/env_bench.py
	$(PY) bench/update_bench.py
	$(PY) bench/ensemble_bench.py
	$(PY) bench/train_bench.py
	$(PY) bench/differential_game.py
	$(PY) bench/memory_bench.py
	$(PY) bench/mixture_bench.py

# Time to 80% capture in A per algorithm (docs/performance.md): 6 runs of at most 15 min,
# two at a time on one thread each, about 45 min.
CAPTURE_DIR ?= results/time_to_80
bench-capture: install
	$(VENV)/bin/rcmac-train --multirun +preset=reproduce hydra/launcher=joblib \
	    hydra.launcher.n_jobs=2 scenario=a algo=rcmac,maddpg,masac seed=0,1 \
	    train.max_minutes=15 train.stop_capture_rate=0.8 eval.episodes=200 \
	    eval.scripted_opponents=false hydra.sweep.dir=$(CAPTURE_DIR)
	$(PY) bench/time_to_capture.py $(CAPTURE_DIR)

# Does it hunt? (docs/training.md#the-recipe) The fixed-opponent regression case in A: hunters
# learn alone against scripted evaders (the preset's mix: straight 70% of the games, potential
# 20%, evasive 10%) with the recipe, RCMAC (rcmac_hunt) and MASAC, HUNT_SEEDS
# seeds, HUNT_FRAMES frames each, two runs at a time on one thread each; then `make train`
# (the self-play recipe, 15 minutes per seed). Every run's test and panel results, every seed shown: bench/results/hunt.json.
HUNT_DIR    ?= results/hunt
HUNT_SEEDS  ?= 0,1,2
HUNT_FRAMES ?= 400000
HUNT := $(VENV)/bin/rcmac-train --multirun hydra/launcher=joblib \
	hydra.launcher.n_jobs=2 seed=$(HUNT_SEEDS) train.max_frames=$(HUNT_FRAMES) \
	train.max_minutes=30 train.num_threads=1 train.progress=false eval.scripted_episodes=500
bench-hunt: install
	$(HUNT) '+preset=[make_train,hunt]' agent@algo.hunters=rcmac_hunt,masac \
	    agent@algo.evader=scripted algo.evader.policy=straight \
	    hydra.sweep.dir=$(HUNT_DIR)/fixed_straight
	$(HUNT) $(RECIPE) train.max_frames=null \
	    train.max_minutes=15 hydra.sweep.dir=$(HUNT_DIR)/selfplay
	$(PY) bench/hunt_bench.py $(HUNT_DIR)/fixed_straight/* $(HUNT_DIR)/selfplay/*

# The CUDA path (game + learning on the GPU) and its speed, on a machine with a GPU.
bench-cuda: install
	$(PY) bench/cuda_check.py

# The comparison campaign (docs/results.md#the-campaign): RCMAC, MADDPG and MASAC with the
# training recipe in A (5 seeds), B and C (3 seeds) and RCMAC's competitor_mode ablation in
# B, the same frames per run (rcmac/campaigns/comparison.yaml), two runs at a time; then the
# cross-algorithm tournament and the report. Run it again after a kill or a stopped machine:
# finished runs are skipped, interrupted ones resume from their checkpoints.
# `make reproduce ONLY=a` for one scenario; `.venv/bin/rcmac-campaign comparison --status`.
REPRO_DIR ?= results/comparison
ONLY      ?=
reproduce: install
	$(VENV)/bin/rcmac-campaign comparison --out $(REPRO_DIR) $(if $(ONLY),--only $(ONLY))

# The earlier comparison at the paper's settings (docs/results.md#the-papers-settings-5-minutes-per-run):
# 3 seeds each, 5 minutes of training per run, about 105 min on 2 cores.
PAPER_DIR     ?= results/reproduce
REPRO_MINUTES ?= 5
REPRO_SEEDS   ?= 0,1,2
SWEEP := $(VENV)/bin/rcmac-train --multirun +preset=reproduce hydra/launcher=joblib \
	hydra.launcher.n_jobs=2 train.max_minutes=$(REPRO_MINUTES) seed=$(REPRO_SEEDS)
reproduce-paper: install
	$(SWEEP) algo=rcmac,maddpg,masac scenario=a,b,c hydra.sweep.dir=$(PAPER_DIR)/comparison
	$(SWEEP) algo=rcmac scenario=b algo.hunters.competitor_mode=adversarial \
	    algo.evader.competitor_mode=adversarial hydra.sweep.dir=$(PAPER_DIR)/ablation
	$(VENV)/bin/rcmac-report $(PAPER_DIR)

report: install
	$(VENV)/bin/rcmac-report $(REPRO_DIR)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
