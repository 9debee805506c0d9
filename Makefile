# The two commands of the README. Both set up whatever is missing first (scripts/setup.sh).
.PHONY: setup demo test bench

setup:
	@bash scripts/setup.sh

# The main job on the built-in paper scenes: the reproduction of the paper's Table 2.
demo: setup
	.venv/bin/afford table2

test: setup
	.venv/bin/python -m pytest

bench: setup
	.venv/bin/python benchmarks/bench_reasoner.py
