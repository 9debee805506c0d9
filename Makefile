# The two commands of the README. Both set up whatever is missing first (scripts/setup.sh).
.PHONY: setup demo test bench

setup:
	@bash scripts/setup.sh

# The main job on the built-in paper scenes: the reproduction of the paper's Table 2, then the free and
# forbidden approach directions of scene 1's cup from its point clouds.
demo: setup
	.venv/bin/afford table2
	.venv/bin/afford directions scenes/scene1_clouds.npz --main cup

test: setup
	.venv/bin/python -m pytest

bench: setup
	.venv/bin/python benchmarks/bench_reasoner.py
	.venv/bin/python benchmarks/bench_directions.py
	.venv/bin/python benchmarks/bench_perception.py
