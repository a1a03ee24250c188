# Two commands do all set-up on a fresh machine: `make demo` and `make test`.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint graphviz render bench

$(STAMP): pyproject.toml setup.py
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@touch $(STAMP)

# Rendering diagrams needs Graphviz's `dot`: installed from Debian when we are root.
graphviz:
	@command -v dot >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq graphviz >/dev/null) \
	      || echo "warning: could not install graphviz; rendering will need: apt-get install graphviz"; \
	  else echo "graphviz is missing; to render diagrams run: sudo apt-get install graphviz"; fi; }

# The main job: the balance scenario on the full 3D diagram (noise on), with its figure and a
# standalone Meshcat replay in out/.
demo: $(STAMP) graphviz
	@mkdir -p out
	$(VENV)/bin/diablo-drake simulate balance --plot out/balance.png --html out/balance.html
	@echo "open out/balance.png (figure) and out/balance.html (3D replay in a browser)"

test: $(STAMP) graphviz
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# Speed and scale, outside the test suite (about 2 min on 2 cores): the medians of several
# runs -> benchmarks/results.json and benchmarks/results.md (see benchmarks/run.py).
bench: $(STAMP)
	$(PY) benchmarks/run.py
