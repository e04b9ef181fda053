# Two commands for users: `make eval` (the standalone paper evaluation) and `make test` (default suite).
# Every target creates .venv from nothing when it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= results/eval
export MUJOCO_GL ?= egl

.PHONY: setup eval eval-paper envelope learning test test-slow bench lint clean

# constraints.txt pins every package to the version the results were measured with (pyproject.toml keeps ranges).
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# CPU torch first, so that the `train` extra does not pull a CUDA build.
	$(BIN)/python -m pip install -q -c constraints.txt torch==2.13.0
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[train,dev,distributed]"
	@# Offscreen rendering needs EGL; install Debian's package when it is missing (root only).
	@ldconfig -p 2>/dev/null | grep -q libEGL.so.1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && \
	  apt-get update -qq && apt-get install -y -qq libegl1 libgl1 libgles2 >/dev/null; } || \
	  echo "note: libEGL not found; rendering tests will be skipped"
	touch $(STAMP)

setup: $(STAMP)

eval: setup
	$(BIN)/quad-eval --experiment all --jobs 2 --out $(OUT)

# The same evaluation with the paper's own QP regulariser (minimum torque alone) in every experiment.
eval-paper: setup
	$(BIN)/quad-eval --experiment all --jobs 2 --regulariser paper --out results/eval_paper

# The robustness envelope of the P.C. and HQP rows (not part of eval; ~1 h on 2 cores). RESUME=1 continues a
# killed sweep from its cache; BACKEND=ray runs every rollout as a Ray task.
BACKEND ?= local
envelope: setup
	$(BIN)/quad-eval --experiment envelope --backend $(BACKEND) $(if $(RESUME),--resume) --out results/envelope

# Learning (not part of eval). Every shipped run is a recipe, training/recipes/NAME.json (env, task, knobs, PPO
# settings, steps, seeds, evaluations): `make learning RECIPE=NAME` trains its seeds two at a time (BACKEND=ray: Ray
# tasks) into LEARN/NAME/ and evaluates them as the recipe says; `quad-train --help` lists the recipes.
# Without RECIPE: the learning comparison, the residual trot (recipe residual_trot) against the joint-PD policy from
# scratch (recipe joint_pd) on velocity_hard, 300 000 policy steps a seed, seeds 0-2 (several hours on 2 cores; a
# residual trot run makes 50-130 policy steps/s here, see docs/results/learning*/seed_*/run.json), then the comparison.
RECIPE ?=
LEARN ?= results/learning
learning: setup
ifeq ($(RECIPE),)
	$(BIN)/quad-train --recipe residual_trot --jobs 2 --backend $(BACKEND) --out $(LEARN)/residual_trot
	$(BIN)/quad-train --recipe joint_pd --jobs 2 --backend $(BACKEND) --out $(LEARN)/joint_pd
	$(BIN)/quad-eval --experiment learning --runs $(LEARN)/residual_trot/seed_* $(LEARN)/joint_pd/seed_* --out $(LEARN)
else
	$(BIN)/quad-train --recipe $(RECIPE) --jobs 2 --backend $(BACKEND) --out $(LEARN)/$(RECIPE)
endif

test: setup
	$(BIN)/python -m pytest

test-slow: setup
	$(BIN)/python -m pytest -m slow

bench: setup
	$(BIN)/quad-bench --env --out results/bench

lint: setup
	$(BIN)/ruff check quad_env controllers training tests

clean:
	rm -rf $(VENV) results .pytest_cache
