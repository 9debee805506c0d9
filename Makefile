# The two commands of the README. Both set up whatever is missing first (scripts/setup.sh).
.PHONY: setup demo test bench

setup:
	@bash scripts/setup.sh

# The main job on the built-in paper scenes (afford demo): render them in pybullet, perceive them, Table 2 from the
# perceived graphs, the approach directions, the executions of scenes/sim/demo.json checked against their event
# chains; pictures in out/demo.
demo: setup
	mkdir -p out
	.venv/bin/afford demo --out out/demo

test: setup
	.venv/bin/python -m pytest

bench: setup
	.venv/bin/python benchmarks/bench_reasoner.py
	.venv/bin/python benchmarks/bench_camera.py
	.venv/bin/python benchmarks/bench_sparql.py
	.venv/bin/python benchmarks/bench_store.py --scenes 200
	.venv/bin/python benchmarks/bench_directions.py
	.venv/bin/python benchmarks/bench_perception.py
	.venv/bin/python benchmarks/bench_perception_stream.py
	.venv/bin/python benchmarks/bench_robot.py
	.venv/bin/python benchmarks/bench_sim.py
	.venv/bin/python benchmarks/bench_knowledge.py
