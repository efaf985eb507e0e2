# geoloc: the two commands of the README (`make demo`, `make test`) and `make lint`.
# The environment lives in .venv and is (re)built when it is missing or when pyproject.toml
# (the dependency list) changed: the stamp file is named after a hash of pyproject.toml.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
DEPS_HASH := $(shell $(PYTHON) -c "import hashlib,sys; print(hashlib.sha256(open('pyproject.toml','rb').read()).hexdigest()[:16])")
STAMP := $(VENV)/.geoloc-deps-$(DEPS_HASH)

.PHONY: venv test lint

venv: $(STAMP)

$(STAMP):
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip setuptools wheel
	$(PY) -m pip install -e '.[dev]'
	@rm -f $(VENV)/.geoloc-deps-*
	@touch $@

# Two pytest-xdist workers (a file per worker at a time, so a module's fixtures are built once): the suite is mostly
# single-threaded, and a 2-core machine runs two tests at once. TEST_WORKERS=0 runs it in one process.
# --no-loadscope-reorder: the files in collection order, which tests/conftest.py sorts longest first.
TEST_WORKERS ?= 2
test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# A wheel with the configs inside (conf/ and sweeps/ as geoloc/_conf) for an install outside the checkout:
# pip install dist/geoloc-*.whl
.PHONY: wheel
wheel: $(STAMP)
	$(PY) -m pip wheel --no-deps --no-build-isolation -w dist .

# The paper's claim on this machine: the default city, SAFA-Pol (2-D) against pixel-to-point (2.5D),
# outputs/demo/report.md. Extra settings go through DEMO, e.g. make demo DEMO=overwrite=true
.PHONY: demo
demo: $(STAMP)
	$(PY) -m geoloc.apps.demo $(DEMO)
