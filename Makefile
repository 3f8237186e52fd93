# Shortcuts for the README's two commands (which need no make): `bash scripts/setup.sh demo|test`.
.PHONY: setup demo test lint

setup:
	bash scripts/setup.sh

demo:
	bash scripts/setup.sh demo

test:
	bash scripts/setup.sh test

lint: setup
	.venv/bin/ruff check .
