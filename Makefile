# One command surface for the project: the README, CI and developers all use these targets.
# `make help` lists them.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed
# The extras of pyproject.toml that .venv gets (test includes train).
EXTRAS := test paper

# pyproject.toml is the one list of requirements; tools/requirements.py prints the
# build requirements, dependencies and the named extras for `pip install -r`.
REQUIREMENTS = $(PY) tools/requirements.py

.DEFAULT_GOAL := help

help: ## list the targets
	@grep -hE '^[a-z0-9-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "}; {printf "  %-12s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml tools/requirements.py
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip "tomli>=1.1; python_version < '3.11'"
	$(REQUIREMENTS) $(EXTRAS) | $(PIP) install --quiet -r /dev/stdin
	touch $(STAMP)

venv: $(STAMP) ## create .venv with the Python tools

build: venv ## build the Rust extension (release) into the venv
	$(VENV)/bin/maturin develop --release --quiet

# The tests' build of the extension: the same code with Cargo.toml's ci profile (no fat
# LTO; after `make test-rust`'s build, which it partly reuses, 131 s against 171 s for
# release on the twelfth session's VM).
build-ci: venv
	$(VENV)/bin/maturin develop --profile ci --quiet

compare: build ## main job: shipped trained models against the analytic controller (table + docs/comparison/report.md)
	$(PY) -m training.compare --out docs/comparison

demo: build ## drop the hopper, hold it upright, print the settled contact
	$(PY) -m hopper_env.demo

RESIDUAL_HP := --hp learning_rate=1e-4 --hp clip_range=0.1 --hp 'policy_kwargs=dict(net_arch=[128, 128], log_std_init=-3.0)'
# DAgger warm start, then PPO at a small learning rate and exploration noise.
DAGGER_HP := --hp learning_rate=1e-5 --hp 'policy_kwargs=dict(net_arch=[128, 128], log_std_init=-4.0)'
EVAL := --eval-episodes 64 --no-progress-bar

train-balance: build ## train the shipped Balance agent: PPO from scratch (12 M steps, about 13 min on 2 cores)
	$(PY) -m training.train --algo ppo --env hopper_env/Balance-v0 --total-timesteps 12000000 --eval-freq 500000 $(EVAL)

SEED ?= 0
train-balance-v1: build ## train the pure-RL Balance-v1 agent, SEED=0|1|2 (PPO, linear actor, 12 M steps at 100 Hz; about 10 min on 2 cores)
	$(PY) -m training.train --algo ppo --env hopper_env/Balance-v1 --seed $(SEED) --eval-freq 500000 $(EVAL)

# Balance-v1 with learned integral action (issue 9, item 3; experiment): the pure-RL
# recipe from random initialisation, the policy also observing the integrals of its
# balance errors (conditional: only within 0.1 of balance), under friction and a
# whole-robot mass factor drawn per episode; then the checkpoint with the best mean
# over the comparison's conditions on validation seeds (training.select_checkpoint).
ROBUST_BALANCE := {mu: [0.2, 0.8], mass_factor: [0.8, 1.2]}
train-balance-robust: build ## Balance-v1 experiment: PPO with an error-integral observation under randomised µ and mass, then checkpoint selection (16-18 min)
	$(PY) -m training.train --algo ppo --env hopper_env/Balance-v1 --seed $(SEED) --eval-freq 500000 $(EVAL) \
		--run-name Balance-v1_ppo_integral_$(SEED) --hp 'error_integral={bound: 1.0, window: 0.1}' \
		--hp 'env_kwargs={control_rate: 100, $(patsubst {%,%,$(ROBUST_BALANCE))' --hp 'eval_env_kwargs=$(ROBUST_BALANCE)'
	$(PY) -m training.select_checkpoint runs/Balance-v1_ppo_integral_$(SEED)

# The robust Balance experiment, continued (issue 9, item 3): from the shipped integral
# agent blended with a linear fit of the analytic controller, Augmented Random Search
# (sb3-contrib) on the mean outcome over the comparison's conditions (training
# episodes disjoint from validation and comparison seeds), then the checkpoint that
# does best on validation seeds.
train-balance-robust-search: build ## Balance-v1 experiment: ARS over the comparison's perturbations from the integral agent blended with the analytic law's fit, then checkpoint selection (about 30 min)
	$(PY) -m training.robust_search training/models/Balance-v1_ppo_integral_0 --run-name Balance-v1_ars_blend_$(SEED) \
		--seed $(SEED) --blend-analytic 0.3 --updates 100
	$(PY) -m training.select_checkpoint runs/Balance-v1_ars_blend_$(SEED)

# ... then the shipped search's law behind a low-pass filter of its measured inputs (10 ms)
# with the error integral's window widened to 0.2, searched again for 20 updates from
# there; the start law and its 4 checkpoints judged on validation seeds.
train-balance-robust-filter: build ## Balance-v1 experiment: the ARS agent behind a 10 ms observation filter, integral window 0.2, 20 more ARS updates, then checkpoint selection (about 20 min)
	$(PY) -m training.robust_search training/models/Balance-v1_ars_blend_0 --run-name Balance-v1_ars_filter_$(SEED) \
		--seed $(SEED) --obs-filter 0.01 --integral-window 0.2 --updates 20
	$(PY) -m training.select_checkpoint runs/Balance-v1_ars_filter_$(SEED)

# ... and the same search with the law's torque scaled by a running estimate of the mass
# factor (hopper_env.sb3.MassAdaptVecEnv: the robust controller's estimate, identified
# from the measured motion and the torques applied as the law balances).
train-balance-robust-mass: build ## train the shipped robust Balance agent, SEED=0|1|2: as train-balance-robust-filter, with the torque scaled by a running mass-factor estimate (about 7 min)
	$(PY) -m training.robust_search training/models/Balance-v1_ars_blend_0 --run-name Balance-v1_ars_mass_$(SEED) \
		--seed $(SEED) --obs-filter 0.01 --integral-window 0.2 --mass-adapt --updates 20
	$(PY) -m training.select_checkpoint runs/Balance-v1_ars_mass_$(SEED)

train-balance-dagger: build ## train the shipped DAgger-warm-started Balance agent (about 6 min)
	$(PY) -m training.train --algo ppo --env hopper_env/Balance-v0 --dagger 6 --total-timesteps 1000000 \
		--eval-freq 250000 $(EVAL) $(DAGGER_HP)

train-balance-residual: build ## train the shipped residual Balance agent (about 2 min)
	$(PY) -m training.train --algo ppo --env hopper_env/Balance-v0 --residual 0.1 --total-timesteps 1000000 \
		--eval-freq 250000 $(EVAL) $(RESIDUAL_HP)

train-hop-residual: build ## train the shipped residual Hop agent, under randomised µ and masses (about 6 min)
	$(PY) -m training.train --algo ppo --env hopper_env/Hop-v0 --residual 0.1 --total-timesteps 1500000 \
		--eval-freq 250000 $(EVAL) $(RESIDUAL_HP) --hp 'env_kwargs={mu: [0.3, 0.8], mass_scale: 0.2}'

train-hop-dagger-v1: build ## Hop-v1 experiment: DAgger (time observation, DART noise; about 14 min) then 1 M PPO steps (not shipped, README "Training")
	$(PY) -m training.train --algo ppo --env hopper_env/Hop-v1 --dagger 4 --eval-freq 250000 $(EVAL)

train-hop-residual-v1: build ## Hop-v1 experiment: residual with a critic warm-up, randomised µ and masses (0.75 M of its 3 M steps took about 4 min; not shipped)
	$(PY) -m training.train --algo ppo --env hopper_env/Hop-v1 --residual 0.1 --critic-warmup 30 --n-envs 64 \
		--total-timesteps 3000000 --eval-freq 250000 $(EVAL) $(RESIDUAL_HP) --hp 'env_kwargs={mu: [0.2, 0.8], mass_scale: 0.2}'

train-hop-residual-robust: build ## Hop-v1 experiment: gated residual on the robust controller, randomised µ and mass factor (441 s alone, planning included; not shipped, README "Training")
	$(PY) -m training.train --algo ppo --env hopper_env/Hop-v1 --residual 0.1 --residual-base robust --residual-gate 0.3 \
		--critic-warmup 3 --n-envs 128 --total-timesteps 3200000 --eval-freq 262144 $(EVAL) \
		--hp n_steps=1024 --hp batch_size=8192 --hp n_epochs=3 --hp gae_lambda=0.95 --hp learning_rate=3e-5 \
		--hp clip_range=0.1 --hp target_kl=0.02 --hp 'policy_kwargs=dict(net_arch=[128, 128], log_std_init=-2.5)' \
		--hp 'env_kwargs={mu: [0.2, 0.8], mass_factor: [0.8, 1.2]}'

# Hop-v1 from the analytic controller's hops as reference motions (issue 10; DeepMimic's
# recipe, training.reference): episodes start from states along the controller's hops of
# 0.3-0.7 m, an imitation reward is added in training, and an episode ends once a joint
# is 0.5 rad off its reference; falls end an episode as that does, without a penalty (with
# Hop-v1's 100 the policy tracked the crouch and never pushed off). Validation on the plain Hop-v1.
IMITATION_HP := --hp 'imitation={targets: [0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7], every: 5, weight: 0.1, start_prob: 0.3, terminate: 0.5, scales: [0.3, 3.0, 0.1]}' \
	--hp n_steps=256 --hp batch_size=4096 --hp n_epochs=5 --hp learning_rate=3.0e-4 --hp gae_lambda=0.95 \
	--hp 'policy_kwargs=dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), activation_fn=nn.SiLU, log_std_init=-2.0)' \
	--hp 'env_kwargs={fall_penalty: 0.0}' --hp 'eval_env_kwargs={}'
train-hop-residual-ars: build ## Hop-v1 experiment: phase-gated linear residual on the robust controller by random search over randomised robots, SEED=0|1|2 (about 25 min; not shipped, README "Training")
	$(PY) -m training.hop_search --run-name Hop-v1_ars_residual_$(SEED) --seed $(SEED) --updates 20 --checkpoint-every 5
	$(PY) -m training.select_checkpoint runs/Hop-v1_ars_residual_$(SEED)

train-hop-landing: build ## train the shipped Hop agent, SEED=0|1|2: a linear residual on the robust controller's landing, by random search over randomised robots (16-27 min here)
	$(PY) -m training.hop_search --run-name Hop-v1_ars_landing_$(SEED) --seed $(SEED) --phases landing \
		--scale 0.1 --delta-std 0.05 --learning-rate 0.02 --updates 16 --checkpoint-every 4
	$(PY) -m training.select_checkpoint runs/Hop-v1_ars_landing_$(SEED)

train-hop-imitation: build ## Hop-v1 experiment: PPO with reference-state initialisation and an imitation reward from the analytic hops (20 M steps, about 35 min; README "Training")
	$(PY) -m training.train --algo ppo --env hopper_env/Hop-v1 --seed $(SEED) --n-envs 64 --total-timesteps 20000000 \
		--eval-freq 1000000 $(EVAL) --run-name Hop-v1_ppo_imitation_$(SEED) $(IMITATION_HP)

train-hop-scratch: build ## train the shipped from-scratch Hop agent (about 2 min)
	$(PY) -m training.train --algo ppo --env hopper_env/Hop-v0 --total-timesteps 1500000 \
		--eval-freq 250000 --eval-episodes 10

paper: build ## regenerate the paper's figures and numbers into docs/figures
	$(PY) -m hopper_env.paper docs/figures

test-rust: ## Rust tests of the physics core (optimised, without the extension's fat LTO: Cargo.toml's ci profile)
	cargo test --profile ci --workspace --exclude hopper_py

test-python: build-ci ## pytest of the bindings, and the stub check
	$(PY) -m pytest -q -n auto
	$(PY) -m mypy.stubtest hopper_env._core

lint: venv ## cargo fmt/clippy/doc, ruff check/format
	cargo fmt --all -- --check
	cargo clippy --release --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps -p hopper_core --quiet
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# Venvs of their own, because they pin Gymnasium: the oldest version the envs support
# (the suite's lower end) and RLlib's. Both import the extension that `make build-ci` put
# in the source tree (`hopper_env/_core*.so`, abi3), from the repository root.
OLDEST_VENV := .venv-oldest
RLLIB_VENV := .venv-rllib

$(OLDEST_VENV)/.installed $(RLLIB_VENV)/.installed: %/.installed: pyproject.toml tools/requirements.py | venv
	$(PYTHON) -m venv $*
	$*/bin/pip install --quiet --upgrade pip
	$(REQUIREMENTS) $(if $(findstring rllib,$*),rllib,--lowest gymnasium) testing | $*/bin/pip install --quiet -r /dev/stdin
	touch $@

# The env contract tests (Gymnasium's checkers, the vector env against single envs, the
# wrappers), at the oldest Gymnasium and at RLlib's; what needs SB3 is skipped there.
CONTRACT_TESTS := tests/test_envs.py tests/test_ecosystem.py tests/test_compat.py

test-oldest: build-ci $(OLDEST_VENV)/.installed ## env contract tests at the oldest supported Gymnasium
	PYTHONPATH=$(CURDIR) $(OLDEST_VENV)/bin/python -m pytest -q $(CONTRACT_TESTS)

test-rllib: build-ci $(RLLIB_VENV)/.installed ## RLlib smoke test (2 remote env runners) and the env contract at RLlib's Gymnasium
	PYTHONPATH=$(CURDIR) $(RLLIB_VENV)/bin/python -m pytest -q tests/test_rllib.py $(CONTRACT_TESTS)

ARGS ?= --env hopper_env/Balance-v0 --env-runners 2 --iterations 20
train-rllib: build $(RLLIB_VENV)/.installed ## PPO with Ray RLlib, remote env runners on native vector envs (ARGS="...")
	PYTHONPATH=$(CURDIR) $(RLLIB_VENV)/bin/python -m training.rllib_train $(ARGS)

# test-rllib is not in `test`: its venv (ray + a second torch) takes about 3 min to
# install on a fresh machine, and with it the fresh-clone CI run took 14.2 min of its
# 15 (without it about 11). Run it with `make test-all`.
test: lint test-rust test-python test-oldest ## everything CI runs: lint and all tests

test-all: test test-rllib ## `test` and the RLlib smoke test

bench-venv: venv ## install the bench extra (MuJoCo) into .venv
	$(REQUIREMENTS) bench | $(PIP) install --quiet -r /dev/stdin

bench: build bench-venv ## simulator and env benchmarks against NumPy and MuJoCo, roofline (benchmarks/results/)
	cargo run --release -p hopper_core --example integrator_study
	cargo run --release -q -p hopper_core --example roofline > benchmarks/results/roofline.txt && cat benchmarks/results/roofline.txt
	$(PY) benchmarks/bench_simulator.py > benchmarks/results/simulator.txt && cat benchmarks/results/simulator.txt
	$(PY) benchmarks/bench_envs.py > benchmarks/results/envs.txt && cat benchmarks/results/envs.txt

soak: build ## soak: 10 M env steps of the native vector envs; RSS and threads must stay flat (benchmarks/results/soak.md)
	$(PY) benchmarks/soak.py

clean: ## remove build outputs and the venv
	rm -rf target $(VENV) $(OLDEST_VENV) $(RLLIB_VENV)


.PHONY: help venv build build-ci compare demo train-balance train-balance-v1 train-balance-robust train-balance-robust-search train-balance-robust-filter train-balance-robust-mass train-hop-dagger-v1 train-hop-imitation train-hop-residual-v1 train-balance-dagger train-balance-residual train-hop-residual train-hop-residual-robust train-hop-residual-ars train-hop-landing train-hop-scratch paper test-rust test-python test-oldest test-rllib train-rllib lint test test-all bench-venv bench soak clean
