# The two commands of the README: `make demo` (set up + main job) and `make test` (set up + tests).
.PHONY: setup demo test lint

setup:
	bash scripts/setup.sh

demo: setup
	.venv/bin/vlcsim demo --out-dir renders

test: setup
	.venv/bin/python -m pytest tests

lint: setup
	.venv/bin/ruff check .
