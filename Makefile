# td3lab: `make quickstart` sets up .venv and trains; `make test` runs ruff and the whole test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.td3lab-installed
# Where torch comes from: this project's machines serve the CPU build of 2.13.0 from disk. Elsewhere plain pip takes
# PyPI's default build (CUDA on Linux, several GB); on a machine without a GPU, the CPU wheel is about 200 MB:
#   make quickstart TORCH_PIP_ARGS="--index-url https://download.pytorch.org/whl/cpu"
TORCH_VERSION  ?= 2.13.0
TORCH_PIP_ARGS ?=

.PHONY: setup setup-analysis quickstart test test-quick lint clean study ship report study-stage2 ship-stage2 report-stage2 \
        study-stage3 ship-stage3 report-stage3 study-td3paper \
        study-attribution ship-attribution report-attribution study-stage4 ship-stage4 report-stage4 \
        study-paper-tasks ship-paper-tasks report-paper-tasks bench-study readme-speed docs-speed report-horizon \
        report-stuck-seed study-stage5-per-step ship-stage5-per-step test-cluster mutation

setup: $(STAMP)

# The analysis alone, for make report* (docs/troubleshooting.md, "Can I read a study without torch?"): the libraries
# td3lab.analysis imports, at pyproject.toml's ranges, and td3lab without its training stack (no torch, gymnasium,
# hydra, mujoco or wandb). A full install (make setup) newer than pyproject.toml holds them already.
ANALYSIS_STAMP := $(VENV)/.td3lab-analysis
ANALYSIS_LIBS  := pandas numpy scipy matplotlib pyyaml omegaconf
define ANALYSIS_REQUIREMENTS
import re, sys, tomllib
libs = set(sys.argv[1:])
for dep in tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]:
    if re.match(r"[A-Za-z0-9_.-]+", dep).group(0).lower() in libs:
        print(dep)
endef
export ANALYSIS_REQUIREMENTS

setup-analysis: $(ANALYSIS_STAMP)

$(ANALYSIS_STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	if [ ! $(STAMP) -nt pyproject.toml ]; then \
	    $(BIN)/python -m pip install --quiet --upgrade pip && \
	    $(BIN)/python -c "$$ANALYSIS_REQUIREMENTS" $(ANALYSIS_LIBS) > $(VENV)/analysis-requirements.txt && \
	    $(BIN)/python -m pip install --quiet -r $(VENV)/analysis-requirements.txt && \
	    $(BIN)/python -m pip install --quiet --no-deps -e . ; fi
	touch $(ANALYSIS_STAMP)

# torch first, pinned to the CPU build on this disk; the project's own range is then already satisfied.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet torch==$(TORCH_VERSION) $(TORCH_PIP_ARGS)
	$(BIN)/python -m pip install --quiet -e ".[dev,bench,tensorboard,tune,mujoco,wandb]"
	touch $(STAMP)

# The main job: the quick study (the study's six configurations on Pendulum-v1 x 2 seeds, two runs at a
# time on 2 cores, about 6 minutes), then its report: figures, summary.csv and summary.md.
quickstart: $(STAMP)
	$(BIN)/td3lab-train +sweep=quick
	$(BIN)/td3lab report runs/quick --out reports/quick
	@echo "Open reports/quick/*.png; the table is reports/quick/summary.md. Watch a study: $(BIN)/td3lab status runs/quick"

# The seed study (docs/study.md), Stage 1 (issue 11): six configurations x 3 seeds x 300k steps on BipedalWalker-v3,
# two runs at a time; rerun to resume. keep_buffer lets a finished run be extended (train.total_steps=1000000).
study: $(STAMP)
	$(BIN)/td3lab-train +sweep=ablation_300k

# Copy the study's completed runs into results/ (to commit), then regenerate the shipped report from them.
ship: $(STAMP)
	$(BIN)/td3lab ship runs/ablation --to results/ablation

report: $(ANALYSIS_STAMP)
	$(BIN)/td3lab report results/ablation --out results/ablation/report --readme docs/results.md

# The TD3 paper's own ablation (issue 20): its two rows Stage 1 lacks, single_critic and ddpg_like, with Stage 1's
# settings and seeds, into Stage 1's study (runs/ablation), so that `make ship report` puts them beside the others
# and the report's "Which part of TD3 matters here" (sweeps/claims/td3_paper.yaml) compares all with one baseline.
study-td3paper: $(STAMP)
	$(BIN)/td3lab-train +sweep=ablation_300k ablation=single_critic,ddpg_like

# Stage 2: the baseline's Stage-1 runs extended in place to 1M steps, shipped apart (results/ablation_1m) so that
# Stage 1's 300k comparison stays as shipped (td3lab ship refuses to replace a run with one of another budget).
# One seed at a time on both cores (threads=2), so that each 1M-step run completes, and ships, as soon as it can:
# on this project's 2-core machines two one-thread runs side by side train more steps in all, but each takes
# longer than a session. Completed seeds are skipped, an unfinished one resumes: rerun until all three are done.
STAGE2_SEEDS ?= 0 1 2
study-stage2: $(STAMP)
	for seed in $(STAGE2_SEEDS); do \
	    $(BIN)/td3lab-train +sweep=ablation_stage2 seed=$$seed threads=2 || exit 1; done

ship-stage2: $(STAMP)
	$(BIN)/td3lab ship runs/ablation --to results/ablation_1m --only baseline

report-stage2: $(ANALYSIS_STAMP)
	$(BIN)/td3lab report results/ablation_1m --out results/ablation_1m/report --readme docs/results.md

# Stage 3 (issue 17): Stage 1's six configurations x 3 seeds x 300k steps under the seed study's loop
# (protocol=seed_study), in a study of their own so that Stage 1's per-step runs are never touched; rerun to resume.
study-stage3: $(STAMP)
	$(BIN)/td3lab-train +sweep=ablation_300k protocol=seed_study study=ablation_seed_study

ship-stage3: $(STAMP)
	$(BIN)/td3lab ship runs/ablation_seed_study --to results/ablation_seed_study

# Its own report, then every claim under both loops side by side (results/loops: loops.md, loops_eval.png).
report-stage3: $(ANALYSIS_STAMP)
	$(BIN)/td3lab report results/ablation_seed_study --out results/ablation_seed_study/report --readme docs/results.md
	$(BIN)/td3lab compare per_step=results/ablation seed_study=results/ablation_seed_study --out results/loops

# Attribution (issue 17): the configurations whose verdict flips between the loops, under td3lab's loop with one of
# the seed loop's switches on at a time (sweeps/attribution.yaml), one study a switch; seed by seed, the switch most
# likely to decide first, so that a cut session leaves matched seeds. Rerun to resume.
ATTRIBUTION = warmup:train.warmup=policy update_every:train.update_every=episode \
              truncation_as_terminal:train.truncation_as_terminal=true

# Three seeds a cell, as (switch:seed): seed 0 of each switch, then seeds 1 and 2 (a fresh clone runs all nine
# sweeps of two runs; every shipped run was made on an AMD EPYC). A cell whose runs come from two CPU kinds says so in the comparison's
# caption. A pair of 300k-step runs is 60-70 min on 2 cores; completed runs are skipped: rerun to resume.
ATTRIBUTION_RUNS ?= warmup:0 update_every:0 truncation_as_terminal:0 update_every:1 truncation_as_terminal:1 \
                    warmup:1 update_every:2 truncation_as_terminal:2 warmup:2
study-attribution: $(STAMP)
	for r in $(ATTRIBUTION_RUNS); do for s in $(ATTRIBUTION); do if [ "$${s%%:*}" = "$${r%%:*}" ]; then \
	    $(BIN)/td3lab-train +sweep=attribution study=attribution_$${r%%:*} $${s#*:} \
	        hydra.sweeper.params.seed=$${r##*:} || exit 1; fi; done; done

ship-attribution: $(STAMP)
	for s in $(ATTRIBUTION); do study=attribution_$${s%%:*}; \
	    if [ -d runs/$$study ]; then $(BIN)/td3lab ship runs/$$study --to results/$$study || exit 1; fi; done

# The attributed configurations under both loops and each switch shipped so far, side by side (results/attribution:
# loops.md, loops_eval.png); the other claims are named as not compared.
report-attribution: $(ANALYSIS_STAMP)
	loops=""; for s in $(ATTRIBUTION); do d=results/attribution_$${s%%:*}; \
	    if [ -d $$d ]; then loops="$$loops $${s%%:*}=$$d"; fi; done; \
	$(BIN)/td3lab compare per_step=results/ablation $$loops seed_study=results/ablation_seed_study \
	    --out results/attribution --readme docs/results.md

# Stage 4: the seed study's loop at the seed study's budget (sweeps/ablation_seed_budget.yaml: 1,000 training
# episodes, capped at 1.6M env steps), two runs at a time, in the order of priority: (1) baseline and
# no_exploration_noise, seeds 0-2, a seed at a time (all shipped); then Stage 5's (issue 48): (2) policy_delay_1
# and policy_delay_3, seeds 0-2; (3) baseline seeds 3 and 4. 148-318 min a run, two at a time on 2 cores (the
# shipped runs' wall time, median 179); completed runs are skipped, a stopped one resumes from its checkpoint:
# rerun until all are done, and ship each completed run at once (make ship-stage4).
STAGE4 = baseline,no_exploration_noise:0 baseline,no_exploration_noise:1 baseline,no_exploration_noise:2 \
         policy_delay_1,policy_delay_3:0 policy_delay_1,policy_delay_3:1 policy_delay_1,policy_delay_3:2 baseline:3,4

study-stage4: $(STAMP)
	for s in $(STAGE4); do \
	    $(BIN)/td3lab-train +sweep=ablation_seed_budget ablation=$${s%%:*} seed=$${s#*:} || exit 1; done

ship-stage4: $(STAMP)
	$(BIN)/td3lab ship runs/ablation_seed_budget --to results/ablation_seed_budget

# Stage 5 (issue 48), priorities 3 and 4, td3lab's loop to the seed study's horizon: small_tau to 1,000 episodes
# (sweeps/ablation_per_step_budget.yaml, about 400-500k steps a run, 1-1.5 h a pair), then both policy delays to
# Stage 2's 1M steps beside Stage 2's baselines (sweeps/ablation_stage2.yaml, about 2-2.5 h a pair). Priorities 1 and
# 2 (the seed study's loop) are make study-stage4's. Ship: make ship-stage5-per-step, then make report-horizon.
STAGE5_PER_STEP = small_tau:0,1 small_tau:2
study-stage5-per-step: $(STAMP)
	for s in $(STAGE5_PER_STEP); do \
	    $(BIN)/td3lab-train +sweep=ablation_per_step_budget ablation=$${s%%:*} seed=$${s#*:} || exit 1; done
	for s in 0 1 2; do \
	    $(BIN)/td3lab-train +sweep=ablation_stage2 ablation=policy_delay_1,policy_delay_3 seed=$$s || exit 1; done

ship-stage5-per-step: $(STAMP)
	$(BIN)/td3lab ship runs/ablation_per_step_budget --to results/ablation_per_step_budget
	$(BIN)/td3lab ship runs/ablation --to results/ablation_1m --only policy_delay_1 --only policy_delay_3

report-stage4: $(ANALYSIS_STAMP)
	$(BIN)/td3lab report results/ablation_seed_budget --out results/ablation_seed_budget/report --readme docs/results.md

# td3lab beside the TD3 paper's own learning curves (sweeps/td3_paper_tasks.yaml, docs/results.md): the baseline on
# HalfCheetah-v5 and Hopper-v5, 3 seeds x 300k steps, under the paper's loop first, then under td3lab's per-step
# loop; a pair of runs about 40 minutes on 2 cores. `td3lab paper` compares them with the paper's ten seeds a task
# (results/td3_paper_reference/, copied from the authors' repository).
study-paper-tasks: $(STAMP)
	for p in td3_paper per_step; do $(BIN)/td3lab-train +sweep=td3_paper_tasks protocol=$$p || exit 1; done

ship-paper-tasks: $(STAMP)
	$(BIN)/td3lab ship runs/td3_paper_tasks --to results/td3_paper_tasks

report-paper-tasks: $(ANALYSIS_STAMP)
	$(BIN)/td3lab paper results/td3_paper_tasks --out results/td3_paper_tasks/report --readme docs/results.md

# The seed study's claims at its horizon (850 episodes) under each loop, from every shipped study of that loop
# (td3lab horizon's rules): the README's first table and its figure. A study of a loop shipped later joins its list.
HORIZON_PER_STEP   = results/ablation,results/ablation_1m
HORIZON_SEED_STUDY = results/ablation_seed_study,results/ablation_seed_budget
report-horizon: $(ANALYSIS_STAMP)
	$(BIN)/td3lab horizon per_step=$(HORIZON_PER_STEP) seed_study=$(HORIZON_SEED_STUDY) --out results/horizon \
	    --readme README.md

# Why Stage 4's no_exploration_noise seed 2 stands still: its replay at its own commit (57c05fa, AMD EPYC: episodes
# 1-20 and its evaluations at 5k-15k identical to the shipped run's) to 20k steps, its actors before and after it stopped
# moving, measured by td3lab saturation (docs/results.md, "Why a seed stands still"); about 2 minutes.
STUCK_RUN = results/stage4_stuck_seed/no_exploration_noise/train.total_steps=20000/seed_2
report-stuck-seed: $(STAMP)
	$(BIN)/td3lab saturation "$(STUCK_RUN)" --checkpoint actor_ep7 --checkpoint actor_ep8 --checkpoint actor_ep9 \
	    --checkpoint actor_ep10 --checkpoint actor_final --out results/stage4_stuck_seed --readme docs/results.md

# The speed of a study's runs in the mode studies run them (docs/speed.md, "The study mode"): two real runs at once,
# each in a study's config, under both loops; into results/bench/<date>_study_<cpu>.json beside the bench's other
# measurements. Stop the studies first: it times the machine. BENCH_STUDY_ARGS adds options, e.g. another
# checkout's trainer to compare with: BENCH_STUDY_ARGS="--train-cmd ../main/.venv/bin/td3lab-train".
BENCH_STUDY_ARGS ?=
bench-study: $(STAMP)
	mkdir -p results/bench
	$(BIN)/td3lab bench --study $(BENCH_STUDY_ARGS) --json results/bench/$$(date -u +%Y-%m-%d)_study_$$($(BIN)/python \
	    -c "from td3lab.bench.common import cpu_slug; print(cpu_slug())").json

# The README's speed figures (its results:speed block) from the bench's JSONs in results/bench/: a bench and a
# study-mode bench, the ones the README names; point these at new ones after measuring again.
SPEED_BENCH ?= results/bench/2026-12-18_amd-epyc-2core.json
SPEED_STUDY ?= results/bench/2026-12-18_study-dccb52d_amd-epyc-2core.json
readme-speed: $(STAMP)
	$(BIN)/td3lab speed $(SPEED_BENCH) $(SPEED_STUDY) --readme README.md

# docs/speed.md's bench outputs (its results:bench-* blocks, each a bench's text again from its JSON) and its
# study-mode comparisons (its results:speed-study-* blocks) from the JSONs in results/bench/, each pair A B: main's
# code, then the code it is compared with, timed in turn on one machine.
STUDY_BENCH = results/bench/2026-12-18_study
docs-speed: $(STAMP)
	for b in intel-xeon:2026-12-15_intel-xeon-2core episode-schedule:2026-12-15_episode-schedule_intel-xeon-2core \
	         amd-epyc:2026-12-18_amd-epyc-2core; do \
	    $(BIN)/td3lab bench-text results/bench/$${b#*:}.json --readme docs/speed.md --name bench-$${b%%:*} || exit 1; done
	$(BIN)/td3lab speed-compare $(STUDY_BENCH)_amd-epyc-2core.json $(STUDY_BENCH)-before-57c05fa_amd-epyc-2core.json \
	    --readme docs/speed.md --name speed-study-f32d6fb
	$(BIN)/td3lab speed-compare $(STUDY_BENCH)-dccb52d_amd-epyc-2core.json \
	    $(STUDY_BENCH)-before-57c05fa-2nd_amd-epyc-2core.json \
	    $(STUDY_BENCH)-ab1-per-step-dccb52d_amd-epyc-2core.json $(STUDY_BENCH)-ab1-per-step-57c05fa_amd-epyc-2core.json \
	    $(STUDY_BENCH)-ab2-per-step-dccb52d_amd-epyc-2core.json $(STUDY_BENCH)-ab2-per-step-57c05fa_amd-epyc-2core.json \
	    --readme docs/speed.md --name speed-study-dccb52d

lint: $(STAMP)
	$(BIN)/ruff check .

# One pytest worker a core (pytest-xdist), each test file on one worker so that a module's fixtures are built once;
# the slowest tests are listed at the end. pytest's exit code 5 (no tests collected) is a failure here, not a pass.
# About 15 minutes on a quiet 2-core machine, the setup included (measured on fresh clones: 15-17).
test: $(STAMP) lint
	$(BIN)/pytest -n auto --dist loadfile --durations=15; rc=$$?; if [ $$rc -eq 5 ]; then echo "pytest collected no tests"; exit 1; fi; exit $$rc

# Sweeps on the real engines (tests/test_cluster.py): tests/cluster.py brings up a single-node Slurm cluster and a
# Ray head on 127.0.0.1 in a temp dir, runs the tests, and stops every daemon it started by its PID, also when a test
# fails. As root it installs Debian's slurm-wlm and munge where missing (otherwise it names them and exits 2); Ray
# comes from the ray extra. Not part of make test (there the same tests skip); .ci/run runs it after make test.
# About 5 minutes on a quiet 2-core machine.
RAY_STAMP := $(VENV)/.td3lab-ray-installed
$(RAY_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[ray]"
	touch $(RAY_STAMP)

test-cluster: $(RAY_STAMP)
	$(BIN)/python tests/cluster.py -- $(BIN)/pytest tests/test_cluster.py -p no:cacheprovider -v -rs

# Mutation testing: mutmut 3 over the modules behind every verdict and every update ([tool.mutmut] in
# pyproject.toml: which modules, which tests), each mutant against the tests that reach it; then tests/mutation.py's
# report (a module: mutants, killed, timed out, survived; every survivor with its reason) into results/mutation/.
# Stopped (a crash, Ctrl-C, a bench), it resumes where it stopped when run again at the same commit on a clean tree;
# the report is written only once every mutant has a result. Not part of make test.
MUTATION_STAMP := $(VENV)/.td3lab-mutation-installed
$(MUTATION_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[mutation]"
	touch $(MUTATION_STAMP)

mutation: $(MUTATION_STAMP)
	$(BIN)/python tests/mutation.py prepare
	start=$$(date +%s); $(BIN)/mutmut run --max-children 2; status=$$?; \
	$(BIN)/python tests/mutation.py report --out results/mutation --docs docs/extending.md \
	    --seconds $$(( $$(date +%s) - start )) && exit $$status

# The quick tier, for working on the code (the whole suite is make test, which CI runs): about 2 minutes.
test-quick: $(STAMP)
	$(BIN)/pytest -m quick -q

clean:
	rm -rf $(VENV) runs outputs multirun reports
