# Fresh machine: `make demo` or `make test` installs what it needs (libLLVM if needed, .venv) first.
# `make demo` needs only libLLVM and the package; `make test` adds Chromium and the test and lint tools.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup setup-test demo test lint docs bench mutation clean

setup: $(VENV)/.installed-demo

setup-test: $(VENV)/.installed-test

$(VENV)/.installed-demo: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh demo
	touch $@

$(VENV)/.installed-test: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh test
	touch $@ $(VENV)/.installed-demo

demo: setup
	$(VENV)/bin/rig validate --component table1-4pin --rig default --trials 30 --out outputs/demo-4pin \
		--json outputs/demo.json
	$(VENV)/bin/rig validate --component dp15 --rig default --trials 30 --angles auto --out outputs/demo-dp15 \
		--json outputs/demo-dp15.json

# the architecture (import contracts), style, the manual, then the tests
lint: setup-test
	$(VENV)/bin/ruff check rig pipeline tests benchmarks scripts
	$(VENV)/bin/ruff format --check rig pipeline tests benchmarks scripts
	$(VENV)/bin/lint-imports

docs: setup-test
	$(VENV)/bin/mkdocs build --strict --quiet --site-dir $$(mktemp -d)

test: lint docs
	HOME=$$(mktemp -d) $(PY) -m pytest -q

bench: setup
	$(PY) benchmarks/foundation.py --json outputs/bench-foundation.json

# mutation testing (docs/mutation.md): every mutant of pipeline/ and of the rig's scoring and motion
# models against the fast tests that reach it; hours on two cores, so not part of `make test` or CI.
# Results are kept in mutants/: a second run tests only what changed.
mutation: setup-test
	HOME=$$(mktemp -d) $(VENV)/bin/mutmut run
	$(VENV)/bin/mutmut export-cicd-stats && cat mutants/mutmut-cicd-stats.json

clean:
	rm -rf $(VENV) build *.egg-info site
