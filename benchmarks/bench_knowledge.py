"""Benchmark: object knowledge (reasoner/object_knowledge.py, reasoner/classification.py).

Prints (1) the HermiT classification of kitchens of 14, 26 and 206 objects (scenes/knowledge/kitchen.json repeated,
each copy's ids suffixed, every object with knowledge, one hand holding every copy's spoon and spatula; target: 200
objects under 10 s) and of a scene whose 50 parts are all different (the classification's worst case: its cost
grows with the shapes, not the objects), each in a fresh process with a fresh cache, so that Java's start counts,
beside one main's analysis of the same scene without its knowledge; (2) one main's analysis with the classification
cached, in this process (warm, target under 10 ms) and in a fresh process through ``afford analyze`` (cold: Python,
the ontology's knowledge layer and the cache entry read; target under 1 s), each beside the same analysis of the
scene without its knowledge, and the ratios. Run: ``python benchmarks/bench_knowledge.py``.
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
COPIES = (1, 2, 17)
DISTINCT = 50  # covers over objects of as many different categories: a scene whose parts are all different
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


def distinct_parts(count: int, knowledge: bool = True) -> dict:
    """``count`` parts that are all different: object a<k> of the k-th category (in turn, sorted by label) with a
    cover (or, on the second round, a lid) b<k> that fits over it."""
    layer = object_knowledge.knowledge_layer(load_knowledge_base())
    names = sorted(name for name in layer.categories if name[:1].islower())
    objects = [{"id": "table"}, {"id": "hand", "hand": True}]
    for k in range(count):
        below = {"id": f"a{k}", "category": names[k % len(names)]}
        above = {"id": f"b{k}", "category": ("cover", "lid")[k // len(names) % 2], "facts": [["fitsOver", f"a{k}"]]}
        if not knowledge:
            below.pop("category"), above.pop("category"), above.pop("facts")
        objects += [below, above]
    return {"name": f"{count} distinct parts", "objects": objects, "touching": []}


SCENES = {"kitchens": (kitchens, "cup_0"), "distinct": (distinct_parts, "a0")}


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
    print("HermiT classification of a scene's knowledge (a fresh process and cache each time, Java's start "
          "included), beside one main's analysis without the knowledge (in this process, best of 20):")
    for kind, size in [*(("kitchens", copies) for copies in COPIES), ("distinct", DISTINCT)]:
        make, main = SCENES[kind]
        scene, plain = scene_from_dict(make(size)), scene_from_dict(make(size, knowledge=False))
        with tempfile.TemporaryDirectory() as cache:
            done = subprocess.run([sys.executable, __file__, "--classify", kind, str(size)], capture_output=True,
                                  text=True, check=True, cwd=ROOT, env={**os.environ, "XDG_CACHE_HOME": cache})
        seconds, parts, shapes = json.loads(done.stdout)
        without = timed(lambda: analyse(kb, plain, main))
        verdict = "" if kind != "kitchens" or len(scene.objects) < 200 else \
            f"; target {CLASSIFY_TARGET:g} s: {'met' if seconds < CLASSIFY_TARGET else 'MISSED'}"
        print(f"  {scene.name}: {len(scene.objects):4d} objects ({parts} parts, {shapes} shapes): classified in "
              f"{seconds:6.2f} s; analysis without knowledge {without * 1e3:.2f} ms (ratio {seconds / without:,.0f})"
              f"{verdict}")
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


def classify_once(kind: str, size: int) -> None:
    """Classify the scene ``SCENES[kind]`` of ``size`` in this (fresh) process; print [seconds, parts, shapes]."""
    from reasoner.classification import fact_graph, shaped_parts
    from reasoner.vocabulary import ANY_OBJECT

    kb, scene = load_knowledge_base(), scene_from_dict(SCENES[kind][0](size))
    start = time.perf_counter()
    object_knowledge.scene_knowledge(kb, scene)
    seconds = time.perf_counter() - start
    layer = object_knowledge.knowledge_layer(kb)
    types, facts, *_ = object_knowledge.asked(layer, scene)
    parts, shapes, *_ = shaped_parts(layer.module, fact_graph([*scene.ids, ANY_OBJECT], scene.hand, types, facts))
    print(json.dumps([seconds, len(parts), len(shapes)]))


if __name__ == "__main__":
    if sys.argv[1:2] == ["--classify"]:
        classify_once(sys.argv[2], int(sys.argv[3]))
    else:
        main()
