# distnav: every user job is a `distnav <job>` command (navigator/cli.py) configured by a YAML;
# the targets here are thin aliases of them. `make help` lists the targets, `distnav --help`
# the jobs and `distnav <job> --help` every setting with its default and unit.
# A CUDA user overrides the torch wheel:  make install TORCH_SPEC="torch==2.13.0 --index-url <cuda index>"
PYTHON      ?= python3
VENV        ?= .venv
TORCH_SPEC  ?= torch==2.13.0
PY          := $(VENV)/bin/python
DISTNAV     ?= $(VENV)/bin/distnav
STAMP       := $(VENV)/.distnav-installed
WORKERS     ?= 2
PYTEST_ARGS ?=

# The defaults are the default world's (mp3d, datagen/world/worlds.py): its store, model and
# suite; the small world's are DATA=default, CONFIG=model/configs/default.yaml, SUITE=default.
# make data:   DATA= a name in datagen/configs/ or a YAML path (its `out:` names the store)
DATA        ?= mp3d
# make train:  CONFIG= one YAML or a chain of them, in order; the run is the last one's name
CONFIG      ?= model/configs/mp3d.yaml
TRAIN_ARGS  ?=
# make eval:   SUITE= a name in navigator/configs/ or a YAML of the evaluator's settings;
#              EXPORT= an export folder (default: the suite's, else the evaluator's data/exports/mp3d)
SUITE       ?= mp3d
EXPORT      ?=
EVAL_ARGS   ?=
# make inspect: STORE= a store folder
STORE       ?= data/datasets/mp3d
# make bench:  BENCH= world | data | train | nav | semexp | all
BENCH       ?= all
# make draw / make demo
SPLIT       ?= train
INDEX       ?= 0
TARGET      ?= chair
OUT         ?= data/figures
ABLATE_ARGS ?=

yaml_of = $(if $(filter %.yaml %.yml,$(1)),$(1),$(2)/$(1).yaml)
RUN := $(basename $(notdir $(lastword $(CONFIG))))

.PHONY: help install lint test smoke demo data inspect train train-semexp eval scan-report eval-scans ablate bench draw stats reproduce reproduce-small clean clean-venv

help:
	@echo "make install     the environment in $(VENV) (CPU torch, the package editable, test and ray extras)"
	@echo "make lint        ruff and the import layers (lint-imports)"
	@echo "make test        lint, then the test suite (what CI runs; creates the environment if needed)"
	@echo "make smoke       the pipeline in under 2 minutes: tiny data, 2 training steps, resume, export, 2 episodes -> data/smoke/"
	@echo "make demo        the whole pipeline, small (about 6 min on 2 cores once installed): houses drawn, data, training, evaluation, report -> data/demo/"
	@echo "make data        a training store (DATA=$(DATA): datagen/configs/<name>.yaml or a YAML; WORKERS=$(WORKERS))"
	@echo "make inspect     metadata, bin histograms and a PNG of samples of STORE=$(STORE)"
	@echo "make train       train and export (CONFIG=$(CONFIG)) -> data/runs/<run>/, data/exports/<run>/ (<run>: the last YAML's name)"
	@echo "make train-semexp  SemExp's PPO global policy (CONFIG_SEMEXP=$(CONFIG_SEMEXP); hours on a CPU; RESUME=1 goes on) -> data/runs/semexp/, data/exports/semexp/"
	@echo "make eval        score the methods (SUITE=$(SUITE): navigator/configs/<name>.yaml or a YAML; EXPORT= default the suite's) -> the suite's out:, data/eval/<suite>/"
	@echo "make scan-report  floors, areas, objects, unmapped labels, findable targets and PNGs of SCANS=DIR -> data/scan_report/"
	@echo "make eval-scans  every method on every floor of the scans in SCANS=DIR -> data/eval/scans_<dir>/"
	@echo "make ablate      the five partitions and the regression variant from CONFIG=$(CONFIG), one table -> data/ablate/"
	@echo "make bench       benchmarks (BENCH=$(BENCH): world | data | train | nav | semexp | all) -> data/bench/"
	@echo "make draw        draw one house (SPLIT=$(SPLIT), INDEX=$(INDEX), TARGET=$(TARGET)) -> $(OUT)/"
	@echo "make stats       co-occurrence statistics over 200 procedural houses -> data/stats/"
	@echo "make reproduce   the default export's recipe (data/exports/mp3d): the mp3d store and model, resumable (hours on a CPU) -> data/exports/mp3d_reproduced/"
	@echo "make reproduce-small  the small world's export's recipe (data/exports/shipped), one config chain (4.9 h on 2 cores) -> data/exports/context/"
	@echo "make clean       delete the generated outputs under data/ (everything git ignores there)"
	@echo "make clean-venv  delete the environment"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(TORCH_SPEC)
	$(PY) -m pip install --quiet -e ".[test,ray]"
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports

test: lint
	$(PY) -m pytest -q -n 2 $(PYTEST_ARGS)

# Every stage once, in under 2 minutes (rebuilds data/smoke/): a store of 2 houses, 2 training steps,
# a resume from the last checkpoint to step 3, an export of that checkpoint, 2 episodes.
SMOKE_CKPT := data/smoke/runs/checkpoints/last.ckpt
smoke: $(STAMP)
	rm -rf data/smoke
	$(DISTNAV) data --config datagen/configs/smoke.yaml --workers $(WORKERS)
	$(DISTNAV) train --config model/configs/smoke.yaml
	$(DISTNAV) train --config model/configs/smoke.yaml --trainer.max_steps=3 --ckpt_path $(SMOKE_CKPT)
	$(DISTNAV) export $(SMOKE_CKPT) data/smoke/export --limit-val-batches 1 --precision 32-true
	$(DISTNAV) eval --config navigator/configs/smoke.yaml --workers $(WORKERS)
	@echo "[smoke] done: data/smoke/ (store, runs, export, eval/report.md)"

# The main job on the built-in world, small, every stage once (rebuilds data/demo/):
# houses drawn, a dataset made and inspected, a model trained and exported, episodes scored.
demo: $(STAMP)
	rm -rf data/demo
	$(DISTNAV) draw --world small --split $(SPLIT) --count 2 --target $(TARGET) --out data/demo/figures
	$(DISTNAV) data --config datagen/configs/demo.yaml --workers $(WORKERS)
	$(DISTNAV) inspect data/demo/dataset --png data/demo/figures/samples.png --target $(TARGET)
	$(DISTNAV) train --config model/configs/demo.yaml
	$(DISTNAV) eval --config navigator/configs/demo.yaml --workers $(WORKERS)
	@echo "[demo] report: data/demo/eval/report.md  figures: data/demo/figures/ data/demo/eval/figures/"

data: $(STAMP)
	$(DISTNAV) data --config $(call yaml_of,$(DATA),datagen/configs) --workers $(WORKERS)

inspect: $(STAMP)
	$(DISTNAV) inspect $(STORE) --png data/figures/samples_$(notdir $(STORE)).png

train: $(STAMP)
	$(DISTNAV) train $(foreach c,$(CONFIG),--config $(c)) $(TRAIN_ARGS)
	@echo "[train] run data/runs/$(RUN)/, export data/exports/$(RUN)/ (as the YAML's trainer.default_root_dir and export_dir say)"

# SemExp's global policy (issue 23): stable-baselines3 PPO on the simulator; RESUME=1 goes on
# from the run's latest checkpoint
CONFIG_SEMEXP ?= navigator/rl/configs/semexp.yaml
train-semexp: $(STAMP)
	$(DISTNAV) train-semexp --config $(CONFIG_SEMEXP) $(if $(RESUME),--resume) $(TRAIN_ARGS)

eval: $(STAMP)
	$(DISTNAV) eval --config $(call yaml_of,$(SUITE),navigator/configs) $(if $(EXPORT),--export $(EXPORT)) --workers $(WORKERS) $(EVAL_ARGS)

# Real scans (issue 21): SCANS=DIR of Matterport3D / ScanNet / HM3D / Replica / labelled meshes.
# scan-report first (is every floor read right?), then every method on every floor.
scan-report: $(STAMP)
	$(DISTNAV) scan-report $(SCANS) --out data/scan_report/$(notdir $(abspath $(SCANS)))

eval-scans: $(STAMP)
	$(DISTNAV) eval --config navigator/configs/scans.yaml --scenes-dir $(SCANS) --out data/eval/scans_$(notdir $(abspath $(SCANS))) \
		$(if $(EXPORT),--export $(EXPORT)) --workers $(WORKERS) $(EVAL_ARGS)

ablate: $(STAMP)
	$(DISTNAV) ablate --train-config $(CONFIG) --out data/ablate $(ABLATE_ARGS)

bench: $(STAMP)
	$(DISTNAV) bench $(BENCH)

draw: $(STAMP)
	$(DISTNAV) draw --split $(SPLIT) --index $(INDEX) --target $(TARGET) --out $(OUT)

stats: $(STAMP)
	$(DISTNAV) stats --houses 200

# The recipe of the small world's export (data/exports/shipped/TRAINING.md) as one config chain:
# each training stage's YAMLs are those of the stage before plus its own (the header of
# model/configs/context.yaml says what each adds):
#   1. distnav data --config datagen/configs/default.yaml                  -> data/datasets/default
#   2. distnav train --config default.yaml                                 -> data/runs/default
#   3. distnav train ... default continue --ckpt_path <2's last.ckpt>      -> data/runs/continue (resumed)
#   4. distnav data --config datagen/configs/extra.yaml                    -> data/datasets/extra
#   5. distnav train ... default continue extra --ckpt_path <3's last.ckpt> -> data/runs/extra (resumed)
#   6. distnav train ... default continue extra context --model.init_from <5's last.ckpt>
#                                                                          -> data/runs/context, data/exports/context
# A stage whose export exists is done and skipped (delete data/exports/<run> to redo it); a
# store resumes by itself. It never writes data/exports/shipped: compare with it, copy by hand.
CHAIN := default continue extra context
chain = $(foreach c,$(wordlist 1,$(1),$(CHAIN)),--config model/configs/$(c).yaml)
# the newest last.ckpt of run $(1) into $$ckpt, or stop naming the stage that makes it
last_ckpt = ckpt=$$(ls -t data/runs/$(1)/tb/version_*/checkpoints/last.ckpt 2>/dev/null | head -n 1); \
	test -n "$$ckpt" || { echo "$@: no data/runs/$(1)/tb/version_*/checkpoints/last.ckpt: the $(1) stage did not finish" >&2; exit 1; }
# a stage is done when its export exists
done = test -f data/exports/$(1)/config.json && echo "[reproduce] $(1): data/exports/$(1) exists, skipped"
reproduce-small: $(STAMP)
	$(DISTNAV) data --config datagen/configs/default.yaml --workers $(WORKERS)
	@$(call done,default) || $(DISTNAV) train $(call chain,1) $(TRAIN_ARGS)
	@$(call done,continue) || { $(call last_ckpt,default); \
		$(DISTNAV) train $(call chain,2) --ckpt_path "$$ckpt" $(TRAIN_ARGS); }
	$(DISTNAV) data --config datagen/configs/extra.yaml --workers $(WORKERS)
	@$(call done,extra) || { $(call last_ckpt,continue); \
		$(DISTNAV) train $(call chain,3) --ckpt_path "$$ckpt" $(TRAIN_ARGS); }
	@$(call done,context) || { $(call last_ckpt,extra); \
		$(DISTNAV) train $(call chain,4) --model.init_from "$$ckpt" $(TRAIN_ARGS); }
	@echo "[reproduce-small] data/exports/context: compare it with data/exports/shipped (make eval SUITE=val EXPORT=data/exports/context)"

# The recipe of the default export (data/exports/mp3d/TRAINING.md): the mp3d world's
# 300,000-sample store (resumes by itself), then model/configs/mp3d.yaml, resumed from the
# newest data/runs/mp3d last.ckpt when an earlier run was killed (it trains for hours on a
# CPU), exported to data/exports/mp3d_reproduced (never over the tracked data/exports/mp3d:
# compare with it); done when that export exists. A run that ends on its max_time guard
# exports what it has: delete data/exports/mp3d_reproduced to train on.
reproduce: $(STAMP)
	$(DISTNAV) data --config datagen/configs/mp3d.yaml --workers $(WORKERS)
	@$(call done,mp3d_reproduced) || { ckpt=$$(ls -t data/runs/mp3d/tb/version_*/checkpoints/last.ckpt 2>/dev/null | head -n 1); \
		$(DISTNAV) train --config model/configs/mp3d.yaml --export_dir data/exports/mp3d_reproduced $${ckpt:+--ckpt_path "$$ckpt"} $(TRAIN_ARGS); }
	@echo "[reproduce] data/exports/mp3d_reproduced: compare it with data/exports/mp3d (make eval SUITE=mp3d_val EXPORT=data/exports/mp3d_reproduced)"

# Generated outputs are what git ignores under data/ (.gitignore keeps the shipped export,
# data/README.md and the quoted evaluation reports tracked).
clean:
	git clean -fdX -- data/

clean-venv:
	rm -rf $(VENV)
