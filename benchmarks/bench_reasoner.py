"""Speed of the reasoner, against the targets of issue 2 and against a baseline for each figure.

    python benchmarks/bench_reasoner.py

1. ``afford analyze`` on a paper scene as a fresh process (target: under 1 s), baseline: the same with the
   knowledge-base cache disabled (the ontology parsed and queried afresh).
2. Warm, in one process: one main object of a paper scene (target: under 10 ms), baseline: the same call with
   the scene's facts re-read every time.
3. Every object of a generated 200-object scene as main (target: under 2 s, facts included), baseline: the
   same with the scene's facts read once per main object (measured on 20 mains, scaled).
4. The support-cycle check of a 3,000-object tower (target: under 0.1 s; a search from every object, as
   networkx's find_cycle did, took 19 s for 2,000), baseline: a walk up the supports from every object.
"""

from __future__ import annotations

import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from reasoner.analysis import analyse, scene_facts  # noqa: E402
from reasoner.facts import read_facts  # noqa: E402
from reasoner.knowledge import load_knowledge_base  # noqa: E402
from reasoner.query_plans import PLAN_TERMS  # noqa: E402
from reasoner.scene import SceneObject, make_scene, read_scene, scene_statements  # noqa: E402


def generated_scene(n: int = 200, seed: int = 0):
    """A table with ``n - 1`` objects: most on the table, some stacked, with random side contacts (seeded)."""
    rng = random.Random(seed)
    objects = [SceneObject("table")]
    for i in range(1, n):
        support = "table" if rng.random() < 0.7 else objects[rng.randrange(1, i)].id if i > 1 else "table"
        objects.append(SceneObject(f"object_{i}", on=support))
    touching = set()
    while len(touching) < n // 2:
        a, b = rng.sample(range(1, n), 2)
        touching.add((f"object_{min(a, b)}", f"object_{max(a, b)}"))
    return make_scene(f"generated {n}", objects, sorted(touching))


def cold_process(cache: bool, runs: int = 5) -> float:
    """Median wall time of ``afford analyze`` in a fresh process, in seconds."""
    env = dict(os.environ)
    # A fresh cache directory, or one that cannot be made (under /dev/null): then every run reads afresh.
    env["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="afford-bench-") if cache else "/dev/null/cache"
    command = [sys.executable, "-m", "reasoner.cli", "analyze", str(ROOT / "scenes/scene1.json"), "--main", "cup",
               "--primary", "box", "--secondary", "red_pedestal"]
    subprocess.run(command, env=env, capture_output=True, check=True, cwd=ROOT)  # fills the cache
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(command, env=env, capture_output=True, check=True, cwd=ROOT)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def warm_one_main(kb, scene, runs: int = 300, uncached: bool = False) -> float:
    """Mean time of analysing the apple of ``scene`` (seconds), its scene facts cached or, if ``uncached``,
    re-read on every call."""
    analyse(kb, scene, "apple", "yellow_pedestal", "blue_plate")
    start = time.perf_counter()
    for _ in range(runs):
        if uncached:
            scene_facts.cache_clear()
        analyse(kb, scene, "apple", "yellow_pedestal", "blue_plate")
    return (time.perf_counter() - start) / runs


def all_mains(kb, scene, facts_per_main: bool = False, limit: int | None = None) -> tuple[float, int]:
    scene_facts.cache_clear()
    start = time.perf_counter()
    entries = 0
    for main in scene_facts(scene).objects[:limit]:
        if facts_per_main:
            scene_facts.cache_clear()
        entries += len(analyse(kb, scene, main).actions)
    return time.perf_counter() - start, entries


def tower_check(height: int = 3000, naive: bool = False) -> float:
    """Seconds to check a tower of ``height`` objects for support cycles: the scene's linear walk, or with
    ``naive`` a walk up the supports from every object (quadratic, the baseline)."""
    from reasoner.scene import _support_cycle

    tower = [SceneObject("t0")] + [SceneObject(f"t{i}", on=f"t{i - 1}") for i in range(1, height)]
    start = time.perf_counter()
    if naive:
        support = {obj.id: obj.on for obj in tower}
        for obj in tower:
            seen, node = set(), obj.id
            while node is not None and node not in seen:
                seen.add(node)
                node = support[node]
    else:
        assert _support_cycle(tower) is None
    return time.perf_counter() - start


def report(name: str, seconds: float, target: float, baseline: float) -> None:
    unit, scale = ("ms", 1e3) if target < 0.1 else ("s", 1.0)
    print(f"{name}: {seconds * scale:.3f} {unit} (target {target * scale:g} {unit}: "
          f"{'met' if seconds < target else 'NOT met'}); baseline {baseline * scale:.3f} {unit}, "
          f"ratio baseline/this = {baseline / seconds:.1f}")


def main() -> None:
    kb = load_knowledge_base()
    report("1. cold afford analyze (fresh process)", cold_process(True), 1.0, cold_process(False))
    scene2 = read_scene(ROOT / "scenes/scene2.json")
    report("2. warm, one main of scene 2", warm_one_main(kb, scene2), 0.010,
           warm_one_main(kb, scene2, runs=30, uncached=True))
    big = generated_scene()
    seconds, entries = all_mains(kb, big)
    mains = len(scene_facts(big).objects)
    sample = 20  # the baseline takes about 0.3 s per main: measured on 20 mains, scaled to all of them
    baseline, _ = all_mains(kb, big, facts_per_main=True, limit=sample)
    report(f"3. all {mains} mains of a {mains}-object scene ({entries} verdicts)", seconds, 2.0,
           baseline * mains / sample)
    start = time.perf_counter()
    read_facts(scene_statements(big, PLAN_TERMS), big.name)
    print(f"   of which the scene's objects and supports (query plans, once): {time.perf_counter() - start:.3f} s")
    report("4. support-cycle check of a 3,000-object tower", min(tower_check() for _ in range(5)), 0.1,
           tower_check(naive=True))


if __name__ == "__main__":
    main()
