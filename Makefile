# Every target works from a fresh clone: it creates .venv and installs the
# package (editable, with the dev extras) when pyproject.toml changes.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEST   ?= out/embedded
FUZZ_DEST    ?= out/fuzz
FUZZ_SECONDS ?= 60

.PHONY: all derive report test lint docs sim c-export c-check c-bench mcu-levers bench robustness compare compare-tune sampled sampled-campaign audit corrected offset-free physics deps-mujoco fuzz clean

all: test

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# The optional MuJoCo extra (pip install -e '.[dev,mujoco]'): `make physics` and the
# MuJoCo tests need it (they skip without it); .ci/run installs it.
MUJOCO_STAMP := $(VENV)/.installed-mujoco
$(MUJOCO_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,mujoco]'
	touch $(MUJOCO_STAMP)

deps-mujoco: $(MUJOCO_STAMP)

# generated/ only (a few seconds); the derivation report's 50-digit checks and audits
# are `make report` (tests/test_report.py checks the committed report is current).
derive: $(STAMP)
	$(PY) -m derive --out generated

report: derive
	$(PY) -m derive --out generated --report docs/derivation-report.md --report-only

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check derive runtime tests bench examples docsgen

# Render the numbers of README.md, docs/*.md and embedded/README.md.in from results/
# (docs/rendering.md); `python -m docsgen --check` changes nothing and lists what differs.
docs: $(STAMP)
	$(PY) -m docsgen

sim: $(STAMP)
	$(PY) -m runtime.sim paper --out out/paper

c-export: $(STAMP)
	$(PY) -m runtime.export --dest $(DEST)

c-check: c-export
	$(MAKE) -C $(DEST) check

# Instructions per nhtrack_step_validated (and nhtrack_step) on the emulated
# Cortex-M7 / M4F, with a labelled cycle estimate (also part of c-check).
c-bench: c-export
	$(MAKE) -C $(DEST) bench

# What each emission pass and compiler option does to a step on the MCU: every
# variant derived, exported and measured under QEMU (docs/embedded-cost.md; ~10 min).
mcu-levers: $(STAMP)
	$(PY) -m bench.mcu levers --out out/mcu-levers --docs docs/embedded-cost.md

bench: $(MUJOCO_STAMP)
	$(PY) -m bench --out out/bench

robustness: $(STAMP)
	$(PY) -m runtime.studies.robustness --out out/robustness --docs docs/robustness.md
	$(PY) -m docsgen refresh robustness
	$(PY) -m docsgen

# The derived laws against their peers (docs/comparison.md): out/compare/compare.json and
# the study's block of docs/comparison.md; then results/compare.json (its committed part)
# and every page rendered from it (make docs).
compare: $(STAMP)
	$(PY) -m runtime.studies.compare --out out/compare --docs docs/comparison.md
	$(PY) -m docsgen refresh compare
	$(PY) -m docsgen

# The one tuning procedure of every controller: out/compare/tuning.json and the committed
# picks runtime/studies/compare/tuning.json (what make compare runs).
compare-tune: $(STAMP)
	$(PY) -m runtime.studies.compare.tuning --out out/compare --commit
# The paper's law and the sampled variant side by side (docs/sampled-data.md).
sampled: $(STAMP)
	$(PY) -m runtime.studies.sampled table --out out/sampled

# Parts of the robustness campaign re-run with the sampled variant (docs/robustness.md).
sampled-campaign: $(STAMP)
	$(PY) -m runtime.studies.sampled campaign --out out/sampled

# Adversarial search for states where dV5/dt exceeds each law's bound (15):
# out/audit/audit.json (see derive/audit_search.py; the short version is in make test);
# the offset-free law's rows then go into docs/offset-free-law.md's marked block.
audit: $(STAMP)
	$(PY) -m derive.audit_search --out out/audit
	$(PY) -m derive.offset_free_report --audit out/audit/audit.json --docs docs/offset-free-law.md

# The compiled law and the comparison's peers on a MuJoCo car: agreement with the
# project's plant, then friction, speed, steering stop and noise (docs/physics.md).
physics: $(MUJOCO_STAMP)
	$(PY) -m runtime.studies.physics --out out/physics --docs docs/physics.md
	$(PY) -m docsgen refresh physics
	$(PY) -m docsgen

# The corrected law (k_b = 1) against the paper's on Section V, reference integrator.
corrected: $(STAMP)
	$(PY) -m runtime.studies.corrected --out out/corrected --docs docs/corrected-law.md

# The offset-free law against the paper's where the paper's law keeps an offset (circle at
# l = 1.3, 0.8, 1.4, friction, a slope): reference integrator and 1 kHz sampled data
# (docs/offset-free-law.md's marked block).
offset-free: $(STAMP)
	$(PY) -m runtime.studies.offset_free --out out/offset_free --docs docs/offset-free-law.md

# The C API under libFuzzer + ASan + UBSan, on a fresh export of the bundle:
# the double, float and h = identity builds in parallel, FUZZ_SECONDS each
# (the corpus in $(FUZZ_DEST)/build/fuzz/ is kept, so a rerun continues); then
# the sanitizer builds replay the corpus and run the example; coverage last.
fuzz: $(STAMP)
	$(PY) -m runtime.export --dest $(FUZZ_DEST) --no-measure
	$(MAKE) -C $(FUZZ_DEST) -j3 fuzz FUZZ_SECONDS=$(FUZZ_SECONDS)
	$(MAKE) -C $(FUZZ_DEST) -j2 sanitize
	@if command -v llvm-cov >/dev/null && command -v llvm-profdata >/dev/null; then \
	  $(MAKE) -s -C $(FUZZ_DEST) fuzz-coverage; \
	else echo "fuzz: llvm-cov not found, no coverage report (apt-get install llvm)"; fi

clean:
	rm -rf out build .nhtrack-cache .pytest_cache
