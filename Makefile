# distnav — every user-facing job is a target here. `make help` lists them.
# A CUDA user overrides the torch wheel:  make install TORCH_SPEC="torch==2.13.0 --index-url <cuda index>"
PYTHON      ?= python3
VENV        ?= .venv
TORCH_SPEC  ?= torch==2.13.0
PY          := $(VENV)/bin/python
STAMP       := $(VENV)/.distnav-installed
SPLIT       ?= train
HOUSES      ?= 4
TARGET      ?= chair
OUT         ?= data/figures
PYTEST_ARGS ?=

WORKERS     ?= 2
DATA_OUT    ?= data/datasets/default

.PHONY: help install demo draw stats bench bench-world bench-data bench-train bench-nav data data-paper data-extra inspect train train-more train-extra train-context train-unseen ablate eval eval-ablation test clean-venv

help:
	@echo "make demo        the whole pipeline, small (6 min on 2 cores once installed): houses drawn, data, training, evaluation, report"
	@echo "make draw        draw one house (SPLIT=, INDEX=, TARGET=) to $(OUT)/"
	@echo "make stats       co-occurrence statistics over 200 procedural houses"
	@echo "make data        the default training dataset -> $(DATA_OUT) (WORKERS=$(WORKERS))"
	@echo "make data-paper  the paper-scale dataset (1.2 M samples; see README for time and disk)"
	@echo "make inspect     metadata, bin histograms and a PNG of samples of $(DATA_OUT)"
	@echo "make train       train the default model on $(DATA_OUT) (CPU, about an hour) and export it"
	@echo "make train-more  resume the newest data/runs/default last.ckpt for a second cosine cycle to 8,000 steps (another hour), export it"
	@echo "make data-extra  a second store: 60,000 samples of train houses 600-1799 (about 25 min)"
	@echo "make train-extra resume the newest data/runs/long last.ckpt on both stores to 12,000 steps (another hour), export it"
	@echo "make train-context  fine-tune train-extra's model with the context blocks (a 309-cell field, 3,000 steps, an hour), export it"
	@echo "make train-unseen   fine-tune train-context's model with the loss on targets not yet on the map (2,400 steps, 45 min), export it"
	@echo "make ablate      the five partitions and the regression variant, one table"
	@echo "make eval        score every method on the default test suite (60 episodes) with $(EXPORT) (about 25 min)"
	@echo "make eval-ablation  Ours-CF with every export of make ablate (table III)"
	@echo "make bench       world, data-generation and training benchmarks"
	@echo "make test        create the environment if needed and run the test suite"

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet $(TORCH_SPEC)
	$(PY) -m pip install --quiet -e ".[test,ray]"
	touch $(STAMP)

install: $(STAMP)

# The main job on the built-in world, small, every stage once (rebuilds data/demo/):
# houses drawn, a dataset made and inspected, a model trained and exported, episodes scored.
DEMO_HOUSES ?= 40
demo: $(STAMP)
	rm -rf data/demo
	$(PY) -m datagen.world.draw --split $(SPLIT) --count 2 --target $(TARGET) --out data/demo/figures
	$(PY) -m datagen.dataset.generate --out data/demo/dataset --num-shards $(DEMO_HOUSES) --episodes-per-shard 2 --workers $(WORKERS)
	$(PY) -m datagen.dataset.inspect_store data/demo/dataset --png data/demo/figures/samples.png --target $(TARGET)
	$(PY) -m model.train.cli fit --config model/configs/demo.yaml
	$(PY) -m navigator.eval.evaluate --export data/demo/export --out data/demo/eval --houses 4 --episodes-per-house 1 \
		--methods RandomExp FrontierExp Ours-CF Oracle --semantics detector --figures 1 --workers $(WORKERS)
	@echo "[demo] report: data/demo/eval/report.md  figures: data/demo/figures/ data/demo/eval/figures/"

INDEX ?= 0
draw: $(STAMP)
	$(PY) -m datagen.world.draw --split $(SPLIT) --index $(INDEX) --target $(TARGET) --out $(OUT)

stats: $(STAMP)
	$(PY) -m datagen.world.stats --houses 200

bench: bench-world bench-data bench-train bench-nav

bench-world: $(STAMP)
	$(PY) -m datagen.world.bench_world

bench-data: $(STAMP)
	$(PY) -m datagen.dataset.bench_data

bench-train: $(STAMP)
	$(PY) -m model.train.bench_train --store $(DATA_OUT)

bench-nav: $(STAMP)
	$(PY) -m navigator.eval.bench_nav --export $(EXPORT)

TRAIN_ARGS ?=
train: $(STAMP)
	$(PY) -m model.train.cli fit --config model/configs/default.yaml $(TRAIN_ARGS)

# Continued runs: each finds the newest last.ckpt of the run before it (into $$ckpt) or stops
# and says what to run first; $(1) the run folder under data/runs, $(2) the make target that
# makes it. The config chains: each run's YAML is given after those of the runs before.
newest_last_ckpt = ckpt=$$(ls -t data/runs/$(1)/tb/version_*/checkpoints/last.ckpt 2>/dev/null | head -n 1); \
	test -n "$$ckpt" || { echo "$@: no data/runs/$(1)/tb/version_*/checkpoints/last.ckpt: run make $(2) first" >&2; exit 1; }
need_extra_store = test -d "$(EXTRA_OUT)" || { echo "$@: no $(EXTRA_OUT): run make data-extra first" >&2; exit 1; }
MORE_CONFIGS := --config model/configs/default.yaml --config model/configs/continue.yaml
EXTRA_CONFIGS := $(MORE_CONFIGS) --config model/configs/extra.yaml

# A second cosine cycle to 8,000 steps from make train's last checkpoint (model/configs/continue.yaml)
train-more: $(STAMP)
	@$(call newest_last_ckpt,default,train); \
	echo "[train-more] resuming $$ckpt"; \
	$(PY) -m model.train.cli fit $(MORE_CONFIGS) --ckpt_path "$$ckpt" $(TRAIN_ARGS)

# More data (optional, after train-more): 60,000 samples of train houses 600-1799 (about 25 min)
# (model/configs/extra.yaml names this path)
EXTRA_OUT := data/datasets/extra_h600_1799
data-extra: $(STAMP)
	$(PY) -m datagen.dataset.generate --out $(EXTRA_OUT) --first-house 600 --num-shards 1200 --episodes-per-shard 2 --seed 1 --workers $(WORKERS)

# A third cosine cycle to 12,000 steps on both stores from train-more's last checkpoint (model/configs/extra.yaml)
train-extra: $(STAMP)
	@$(call newest_last_ckpt,long,train-more); \
	$(need_extra_store); \
	echo "[train-extra] resuming $$ckpt"; \
	$(PY) -m model.train.cli fit $(EXTRA_CONFIGS) --ckpt_path "$$ckpt" $(TRAIN_ARGS)

# The wider view (model/configs/context.yaml): a fresh run of the network with context blocks,
# its other weights from train-extra's last checkpoint; exported to data/exports/context
train-context: $(STAMP)
	@$(call newest_last_ckpt,extra,train-extra); \
	$(need_extra_store); \
	echo "[train-context] initialising from $$ckpt"; \
	$(PY) -m model.train.cli fit $(EXTRA_CONFIGS) --config model/configs/context.yaml --model.init_from "$$ckpt" $(TRAIN_ARGS)

# The loss on what the navigator asks (model/configs/unseen.yaml): the pairs whose target is
# not on the map yet, fine-tuned from train-context's last checkpoint; exported to data/exports/unseen
train-unseen: $(STAMP)
	@$(call newest_last_ckpt,context,train-context); \
	$(need_extra_store); \
	echo "[train-unseen] initialising from $$ckpt"; \
	$(PY) -m model.train.cli fit $(EXTRA_CONFIGS) --config model/configs/context.yaml --config model/configs/unseen.yaml --model.init_from "$$ckpt" $(TRAIN_ARGS)

ABLATE_ARGS ?=
ablate: $(STAMP)
	$(PY) -m model.train.ablate --config model/configs/default.yaml --out data/ablate $(ABLATE_ARGS)

EXPORT   ?= data/exports/default
EVAL_ARGS ?=
eval: $(STAMP)
	$(PY) -m navigator.eval.evaluate --export $(EXPORT) --out data/eval/default --workers $(WORKERS) $(EVAL_ARGS)

eval-ablation: $(STAMP)
	$(PY) -m navigator.eval.evaluate --export $(EXPORT) --out data/eval/ablation --workers $(WORKERS) \
		--methods Ours-CF --semantics detector --figures 0 --ablation $(wildcard data/ablate/*/export) $(EVAL_ARGS)

data: $(STAMP)
	$(PY) -m datagen.dataset.generate --out $(DATA_OUT) --workers $(WORKERS)

data-paper: $(STAMP)
	$(PY) -m datagen.dataset.generate --config datagen/configs/paper.json --out data/datasets/paper --workers $(WORKERS)

inspect: $(STAMP)
	$(PY) -m datagen.dataset.inspect_store $(DATA_OUT) --png data/figures/samples_$(notdir $(DATA_OUT)).png

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports

test: lint
	$(PY) -m pytest -q -n 2 $(PYTEST_ARGS)

clean-venv:
	rm -rf $(VENV)
