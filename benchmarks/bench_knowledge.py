"""Benchmark: object knowledge (reasoner/object_knowledge.py).

Prints (1) the HermiT classification of kitchens of 14 and 26 objects (scenes/knowledge/kitchen.json repeated, each
copy's ids suffixed, every object with knowledge), a fresh cache each time (target: 200 objects under 10 s, which
is not run: the time grows about fivefold from 14 to 26 objects, and the figures say how far off the target is);
(2) one main's analysis with the classification cached, in this process (warm, target under 10 ms) and in a fresh
process through ``afford analyze`` (cold: Python, the ontology's knowledge layer and the cache entry read; target
under 1 s), each beside the same analysis of the scene without its knowledge, and the ratios. Run: ``python benchmarks/bench_knowledge.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from reasoner import object_knowledge  # noqa: E402
from reasoner.analysis import analyse  # noqa: E402
from reasoner.knowledge import load_knowledge_base  # noqa: E402
from reasoner.scene import scene_from_dict  # noqa: E402

KITCHEN = ROOT / "scenes" / "knowledge" / "kitchen.json"
COPIES = (1, 2)
CLASSIFY_TARGET, WARM_TARGET, COLD_TARGET = 10.0, 0.010, 1.0
REPEATS = 20


def kitchens(copies: int, knowledge: bool = True) -> dict:
    """``copies`` kitchens on one table, one hand holding every copy's spoon and spatula."""
    base = json.loads(KITCHEN.read_text())
    objects, touching, hand_facts = [{"id": "table"}], [], []
    for copy in range(copies):
        rename = {item["id"]: (item["id"] if item["id"] in ("table", "hand") else f"{item['id']}_{copy}")
                  for item in base["objects"]}
        for item in base["objects"]:
            if item["id"] in ("table", "hand"):
                continue
            new = {**item, "id": rename[item["id"]]}
            if "on" in new:
                new["on"] = rename[new["on"]]
            if "facts" in new:
                new["facts"] = [[rename.get(part, part) if isinstance(part, str) else part for part in fact]
                                for fact in new["facts"]]
            if not knowledge:
                new.pop("category", None)
                new.pop("facts", None)
            objects.append(new)
        touching += [["hand", rename["spoon"]], ["hand", rename["spatula"]]]
        hand_facts += [["holds", rename["spoon"]], ["holds", rename["spatula"]]]
    objects.append({"id": "hand", "hand": True, **({"facts": hand_facts} if knowledge else {})})
    return {"name": f"kitchen x{copies}", "objects": objects, "touching": touching}


def timed(work, repeats: int = REPEATS) -> float:
    """The best of ``repeats`` runs of ``work`` (seconds)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    kb = load_knowledge_base()
    print("HermiT classification of a scene's knowledge (fresh cache each time):")
    for copies in COPIES:
        scene = scene_from_dict(kitchens(copies))
        with tempfile.TemporaryDirectory() as cache:
            os.environ["XDG_CACHE_HOME"] = cache
            object_knowledge._decided.cache_clear()
            start = time.perf_counter()
            analyse(kb, scene, "cup_0")
            seconds = time.perf_counter() - start
        size = len(scene.objects)
        print(f"  {size:4d} objects: {seconds:6.2f} s")
    missed = seconds >= CLASSIFY_TARGET
    print(f"  200 objects: not run; target {CLASSIFY_TARGET:g} s MISSED already at {size} objects" if missed
          else f"  200 objects: not run (target {CLASSIFY_TARGET:g} s)")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["XDG_CACHE_HOME"] = cache
        scene, plain = scene_from_dict(kitchens(1)), scene_from_dict(kitchens(1, knowledge=False))
        analyse(kb, scene, "cup_0")  # classified and cached
        warm = timed(lambda: analyse(kb, scene, "cup_0"))
        without = timed(lambda: analyse(kb, plain, "cup_0"))
        print(f"one main's analysis, warm (best of {REPEATS}): with knowledge {warm * 1e3:.2f} ms, without "
              f"{without * 1e3:.2f} ms (ratio {warm / without:.2f}; target {WARM_TARGET * 1e3:g} ms: "
              f"{'met' if warm < WARM_TARGET else 'MISSED'})")
        with tempfile.TemporaryDirectory() as folder:
            files = {}
            for name, data in (("with", kitchens(1)), ("without", kitchens(1, knowledge=False))):
                files[name] = Path(folder) / f"{name}.json"
                files[name].write_text(json.dumps(data))
            command = [sys.executable, "-m", "reasoner.cli", "analyze", "--main", "cup_0"]
            env = {**os.environ, "XDG_CACHE_HOME": cache}
            subprocess.run([*command, str(files["with"])], capture_output=True, check=True, cwd=ROOT, env=env)
            cold = {name: timed(lambda: subprocess.run([*command, str(path)], capture_output=True, check=True,
                                                       cwd=ROOT, env=env), 3) for name, path in files.items()}
        print(f"afford analyze in a fresh process, the classification cached (best of 3): with knowledge "
              f"{cold['with']:.2f} s, without {cold['without']:.2f} s (ratio {cold['with'] / cold['without']:.2f}; "
              f"target {COLD_TARGET:g} s: {'met' if cold['with'] < COLD_TARGET else 'MISSED'})")


if __name__ == "__main__":
    main()
