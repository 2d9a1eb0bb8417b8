# FPM Studio — the two set-up commands on a fresh machine:
#   make demo   renders the lecture animation of the hyperstatic square (headless) into out/
#   make test   runs the test suite (all but the heavy tier; make test-heavy runs that tier)
# Each creates/reuses the virtual environment .venv and installs what it needs.
VENV   ?= .venv
PY     := $(VENV)/bin/python
FPM    := $(VENV)/bin/fpm
PYTHON ?= python3

.PHONY: demo test test-heavy system-deps bench accuracy clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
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

bench: $(VENV)/.installed
	$(FPM) bench -o out/bench

accuracy: $(VENV)/.installed
	$(FPM) accuracy -o out/accuracy

clean:
	rm -rf out .pytest_cache .hypothesis
