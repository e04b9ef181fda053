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

# The learning comparison (not part of eval): the residual trot and the joint-PD policy from scratch on velocity_hard,
# STEPS policy steps per seed, seeds 0-2, two runs at a time on this machine (BACKEND=ray: Ray tasks), then
# their evaluation on 20 held-out episodes each and the comparison. The documented runs: STEPS=300000, several hours
# on 2 cores (a residual trot run makes 50-100 policy steps/s here; see docs/results/learning*/seed_*/run.json).
# REWARD=precise trains both methods on the precise velocity reward (quad_env/envs/velocity_rewards.py); give it its own
# LEARN folder (make learning REWARD=precise LEARN=results/learning_precise). INIT=NAME=V,... warm-starts the residual
# policy at that mean action (quad-train --init-action; the joint PD starts at its nominal stand as always), e.g.
# make learning REWARD=precise INIT=period=-1,swing_apex=-1,torso_stiffness=1 LEARN=results/learning_warm.
# TABLE=trot_wide gives the residual the wide action table (period 0.44-0.76 s; quad-train --action-table), e.g.
# make learning REWARD=precise TABLE=trot_wide INIT=period=-0.75,swing_apex=-1,torso_stiffness=1 LEARN=results/learning_wide.
# HOLD=NAME=V,... holds those knobs of the residual's table (quad-train --hold-knobs), e.g. the shipped held run: the
# line above with HOLD=torso_dx=0,torso_dy=0,torso_dz=0,torso_droll=0,torso_dpitch=0 LEARN=results/learning_held.
# The shipped run with the QP told μ 0.33 at the start: REWARD=precise TABLE=trot_wide_accel
# INIT=period=-0.75,swing_apex=-1,torso_stiffness=1,command_accel=0.5,qp_mu=-0.6 and that HOLD, LEARN=results/learning_mu.
# With μ and the ramp held too (the shipped learning_residual_trot_mu_held): INIT=period=-0.75,swing_apex=-1,torso_stiffness=1
# HOLD=torso_dx=0,torso_dy=0,torso_dz=0,torso_droll=0,torso_dpitch=0,qp_mu=-0.6,command_accel=0.5.
# FRICTION=1 trains over the residual's friction estimate (quad-train --friction-estimate); the shipped
# learning_residual_trot_friction: that INIT, HOLD=...,qp_mu=0,command_accel=0.5 and FRICTION=1.
STEPS ?= 300000
REWARD ?= legged_gym
INIT ?=
TABLE ?=
HOLD ?=
FRICTION ?=
LEARN ?= results/learning
learning: setup
	$(BIN)/quad-train --env residual --gait trot --task velocity_hard --seeds 0,1,2 --jobs 2 --backend $(BACKEND) \
	  --timesteps $(STEPS) --n-envs 1 --velocity-reward $(REWARD) $(if $(INIT),--init-action $(INIT)) \
	  $(if $(TABLE),--action-table $(TABLE)) $(if $(HOLD),--hold-knobs $(HOLD)) $(if $(FRICTION),--friction-estimate) \
	  --out $(LEARN)/residual_trot
	$(BIN)/quad-train --env joint_pd --task velocity_hard --seeds 0,1,2 --jobs 2 --backend $(BACKEND) \
	  --timesteps $(STEPS) --n-envs 1 --velocity-reward $(REWARD) --out $(LEARN)/joint_pd
	$(BIN)/quad-eval --policy $(LEARN)/residual_trot/seed_* --task velocity_hard --episodes 20 --out $(LEARN)/residual_trot
	$(BIN)/quad-eval --policy $(LEARN)/joint_pd/seed_* --task velocity_hard --episodes 20 --out $(LEARN)/joint_pd
	$(BIN)/quad-eval --experiment learning --runs $(LEARN)/residual_trot/seed_* $(LEARN)/joint_pd/seed_* --out $(LEARN)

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
