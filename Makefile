# `make tour` and `make test` each set up .venv first (python3 -m venv + pip).
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup test tour models bench mutate docs clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	# The CPU build of torch first: a looser requirement would pull a multi-GB CUDA build.
	$(VENV)/bin/pip install torch==2.13.0
	$(VENV)/bin/pip install -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -n 2 --dist loadfile -p no:cacheprovider tests

tour: $(STAMP)
	$(VENV)/bin/inspectlang tour

models: $(STAMP)
	$(VENV)/bin/inspectlang models
	$(VENV)/bin/inspectlang models --shared
	# Three more DAgger rounds on 40 new layouts, under today's planner (docs/benchmarks.md).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --dagger-rounds 3 \
		--dagger-episodes 120 --epochs 4 --seed 1
	# Two more on 40 new layouts with the clearance term of the loss (docs/benchmarks.md).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --dagger-rounds 2 \
		--dagger-episodes 120 --epochs 4 --seed 2 --clearance 5
	# Two more the same way, seed 3 (docs/benchmarks.md, tenth session).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --dagger-rounds 2 \
		--dagger-episodes 120 --epochs 4 --seed 3 --clearance 5
	# Two siblings from here, each two more rounds with counterfactual pairs, seed 6: one draws
	# the obstacle to remove uniformly (eleventh session), one takes the operator's top one. The
	# shipped prior is their weight average (docs/benchmarks.md, twelfth session).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --dagger-rounds 2 \
		--dagger-episodes 120 --epochs 4 --seed 6 --clearance 5 --counterfactuals 0.5 -o build/prior-uniform
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --dagger-rounds 2 \
		--dagger-episodes 120 --epochs 4 --seed 6 --clearance 5 --counterfactuals 0.5 \
		--counterfactual-pick largest -o build/prior-largest
	$(VENV)/bin/inspectlang models --shared --average build/prior-uniform/shared-prior.pt \
		build/prior-largest/shared-prior.pt
	# Two siblings from that average on denser layouts (--scatter 10: 10, 12 and 5 obstacles in
	# turn), seeds 7 and 8; the shipped prior is their average (docs/benchmarks.md, thirteenth
	# session: the same rounds at the old density made the held-out figures worse).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --epochs 4 --seed 7 --clearance 5 --counterfactuals 0.5 \
		-o build/prior-dense7
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --epochs 4 --seed 8 --clearance 5 --counterfactuals 0.5 \
		-o build/prior-dense8
	$(VENV)/bin/inspectlang models --shared --average build/prior-dense7/shared-prior.pt \
		build/prior-dense8/shared-prior.pt
	# Two siblings from that average whose DAgger episodes drive on after touching something (up
	# to 5 contacts), so the states where runs got stuck are labelled too; seeds 21 and 22, averaged
	# (docs/benchmarks.md, fourteenth session).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --dagger-contacts 5 --epochs 4 --seed 21 --clearance 5 \
		--counterfactuals 0.5 -o build/prior-contact21
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --dagger-contacts 5 --epochs 4 --seed 22 --clearance 5 \
		--counterfactuals 0.5 -o build/prior-contact22
	$(VENV)/bin/inspectlang models --shared --average build/prior-contact21/shared-prior.pt \
		build/prior-contact22/shared-prior.pt
	# Two siblings from that average on a crop shifted 1.6 m ahead (5.6 m ahead, 2.4 m behind),
	# seeds 23 and 24, averaged; the shipped prior is that average and the prior it started from,
	# moved onto the same crop, averaged (docs/benchmarks.md, fifteenth session).
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --dagger-contacts 5 --epochs 4 --seed 23 --clearance 5 \
		--counterfactuals 0.5 --crop-shift 1.6 -o build/prior-shift23
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --dagger-contacts 5 --epochs 4 --seed 24 --clearance 5 \
		--counterfactuals 0.5 --crop-shift 1.6 -o build/prior-shift24
	$(VENV)/bin/inspectlang models --shared --average build/prior-shift23/shared-prior.pt \
		build/prior-shift24/shared-prior.pt -o build/prior-shift
	$(VENV)/bin/inspectlang models --shared --average build/prior-shift/shared-prior.pt shipped \
		--crop-shift 1.6
	# One continuation, seed 25, on the expert's corrected labels (a replayed turn ends where it
	# overshoots, sim/expert.py), averaged with the prior it started from (docs/benchmarks.md,
	# eighteenth session). The steps above labelled with the expert before that fix, so running
	# the whole chain again today does not give the shipped prior byte for byte.
	$(VENV)/bin/inspectlang models --shared --start-from shipped --layouts 40 --scatter 10 \
		--dagger-rounds 2 --dagger-episodes 120 --dagger-contacts 5 --epochs 4 --seed 25 --clearance 5 \
		--counterfactuals 0.5 -o build/prior-fix25
	$(VENV)/bin/inspectlang models --shared --average build/prior-fix25/shared-prior.pt shipped

bench: $(STAMP)
	$(VENV)/bin/inspectlang tour -q  # bench_mppi reads the tour's library (cached: under a second)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

# Mutation testing of the core, not part of `test`: mutmut in snapshots of HEAD under /tmp,
# never in the checkout. MODULES=checker,inducer picks modules; SAMPLE=N mutants per module (0: all).
MODULES ?= language,checker,inducer,segment,sis,physics,interpreter,controllers,explain
SAMPLE  ?= 120
mutate: $(STAMP)
	nice -n 19 $(PY) benchmarks/mutate.py --modules $(MODULES) --sample $(SAMPLE)

# docs/cli.md from the argparse definitions (seconds); docs/tutorial.md's outputs and pictures
# by running its commands in a scratch folder (6-8 min on 2 cores: it trains models and runs
# MPC). tests/docs checks that both are current.
docs: $(STAMP)
	$(PY) -m inspectlang.cli._reference docs/cli.md
	$(PY) -m inspectlang.cli._tutorial docs/tutorial.md

clean:
	rm -rf $(VENV) build dist *.egg-info tour-out
