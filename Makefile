# The two commands of the README: `make demo` flies one instruction, `make test` runs the tests.
# Both run the set-up first (fast when nothing changed).
.PHONY: setup demo test bench

setup:
	@bash scripts/setup.sh

demo: setup
	.venv/bin/python bringup.py --instruction "Go to the Ateneum, then the National Theatre, and never fly over the Central Railway Station"

test: setup
	.venv/bin/python -m pytest -q tests

bench: setup
	for b in bench/*.py; do .venv/bin/python $$b || exit 1; done
