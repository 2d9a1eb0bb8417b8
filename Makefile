# FPM Studio — the two set-up commands on a fresh machine:
#   make demo   renders the labelled lecture animation of the hyperstatic square (headless) into out/
#   make test   runs the test suite (all but the heavy tier; make test-heavy runs that tier)
# Each creates the virtual environment .venv when it is missing or older than pyproject.toml or
# the lock, and installs into it exactly the versions the suite passed with (tools/constraints.txt,
# also for the build backend, through PIP_CONSTRAINT). make test-latest tries the newest instead.
VENV   ?= .venv
PY     := $(VENV)/bin/python
FPM    := $(VENV)/bin/fpm
PYTHON ?= python3
LOCK   := tools/constraints.txt
PINNED := PIP_CONSTRAINT=$(abspath $(LOCK)) PIP_DISABLE_PIP_VERSION_CHECK=1

.PHONY: demo test test-heavy test-latest lock system-deps bench perf-doc accuracy clean

$(VENV)/.installed: pyproject.toml $(LOCK)
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(PINNED) $(PY) -m pip install -q pip
	$(PINNED) $(PY) -m pip install -q -e '.[test]'
	@# byte-compile the project, as pip does an installed wheel (an editable install is not; where
	@# PYTHONDONTWRITEBYTECODE is set every start compiled ~110 modules: 0.17 s of the window's first frame)
	$(PY) -m compileall -q engine render tools >/dev/null
	touch $@

system-deps:
	@sh tools/system_deps.sh

demo: $(VENV)/.installed
	@mkdir -p out
	$(FPM) render scenes/hyperstatic_square.yaml -o out/hyperstatic_square.gif --frames-dir out/hyperstatic_square_frames
	$(FPM) run scenes/hyperstatic_square.yaml -o out/hyperstatic_square.json --history out/hyperstatic_square.csv
	@echo "wrote out/hyperstatic_square.gif, its PNG frames, the result JSON and the history CSV"

test: $(VENV)/.installed system-deps
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not heavy"

test-heavy: $(VENV)/.installed system-deps
	$(PY) -m pytest -q -n 2 --dist loadfile -m heavy

# the newest release of every dependency, in its own venv: what breaks shows before it is locked
# (not part of CI's pass/fail; writes out/test-latest.txt)
test-latest: system-deps
	@sh tools/test_latest.sh "$(PYTHON)" "$(LOCK)"

# rewrite the lock from a fresh resolve (then run make test, and commit the lock with its result)
lock:
	@sh tools/lock.sh "$(PYTHON)" "$(LOCK)"

bench: $(VENV)/.installed
	$(FPM) bench -o out/bench

# docs/performance.md is written by fpm bench (machine, commit, load), never by hand
perf-doc: $(VENV)/.installed
	$(FPM) bench --only-end-to-end -o out/bench
	$(FPM) bench --quick -o out/bench --end-to-end-from out/bench/bench_end_to_end.json --doc docs/performance.md

accuracy: $(VENV)/.installed
	$(FPM) accuracy -o out/accuracy

clean:
	rm -rf out .pytest_cache .hypothesis .venv-latest .venv-lock
