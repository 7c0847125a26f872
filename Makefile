# One command to set up and run the main job, one to run the tests.
#   make demo   create .venv, install, plan the paper's mug mission
#   make test   create .venv, install, run the test suite
#   make bench  run the benchmarks (native planner vs Fast Downward, verification)

PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench corpus clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/agm plan grammars/mug.aggl grammars/mug-world.xml grammars/mug-mission.aggt

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

corpus: $(STAMP)
	$(BIN)/python tools/corpus.py --markdown docs/corpus.md

clean:
	rm -rf $(VENV) .pytest_cache
