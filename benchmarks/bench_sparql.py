"""Speed of ``afford sparql`` on Oxigraph against rdflib's own store and engine (issue 11), and of the project's rule
queries on both engines.

    python benchmarks/bench_sparql.py [--sizes 20,50,100] [--baseline-sizes 20,50] [--limit SECONDS]

1. Each example query of ``queries/examples/`` as ``afford sparql`` runs it (knowledge base cached, the full graph
   built, the query run, its answer written as CSV), in a fresh process, on a table with n objects in touching
   pairs: the time of the whole process (``afford sparql ... --format csv`` itself), of building the graph and of
   the query, the triples of the graph and the process's peak memory, for the compact graph in Oxigraph (the default) and, as the baseline, for the graph of
   every binding in rdflib's store and engine (``afford sparql`` before issue 11; ended after ``--limit`` seconds,
   by default only for the sizes it finishes in minutes).
2. The rule queries that read a new scene's facts (``scene_objects``, ``touching``, ``topology``, for every object):
   the scene graph built and queried on rdflib and on Oxigraph, and the queries compiled into plans over the scene's
   triples as ``reasoner.facts.read_facts`` reads them (touching and topology asked for each object), for a paper
   scene, a 200-object scene and 100 objects that all touch.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from reasoner import queries  # noqa: E402
from reasoner.engine import new_graph  # noqa: E402
from reasoner.facts import read_facts  # noqa: E402
from reasoner.query_plans import PLAN_TERMS  # noqa: E402
from reasoner.scene import SceneObject, make_scene, read_scene, scene_statements, scene_to_graph  # noqa: E402

QUERIES = sorted((ROOT / "queries/examples").glob("*.rq"))

# One run of afford sparql's work in a fresh process; prints its figures as JSON.
RUN = """
import json, resource, sys, time
started = time.perf_counter()
from reasoner.affordance_graph import full_graph
from reasoner.result_formats import sparql_text
from reasoner.knowledge import load_knowledge_base
from reasoner.scene import read_scene
scene_path, query_path, engine, all_bindings = sys.argv[1:5]
kb = load_knowledge_base()
scene = read_scene(scene_path)
built = time.perf_counter()
graph = full_graph(kb, scene, engine, all_bindings=all_bindings == "all")
queried = time.perf_counter()
text = sparql_text(open(query_path, encoding="utf-8").read(), graph, query_path, "csv")
done = time.perf_counter()
print(json.dumps({"build": queried - built, "query": done - queried, "triples": len(graph),
                  "rows": text.count("\\n") - 1, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def pairs_scene(n: int) -> dict:
    """A table with ``n`` objects on it, touching in pairs (apple-o2, o3-o4, ...), as scene JSON."""
    ids = ["apple"] + [f"o{i}" for i in range(2, n + 1)]  # an apple, which one example query asks about
    objects = [{"id": "table"}] + [{"id": name, "on": "table"} for name in ids]
    touching = [[ids[i], ids[i + 1]] for i in range(0, n - 1, 2)]
    return {"name": f"pairs {n}", "objects": objects, "touching": touching}


def fresh_run(scene: Path, query: Path, engine: str, limit: float, shape: str = "compact") -> dict | None:
    """The figures of one fresh process (the graph's build and query times, its triples and rows, its wall time and
    peak memory); for the default engine and shape the wall time and peak memory are those of ``afford sparql``
    itself in another fresh process (the first process also counts the graph's triples, which the command does not
    do). None when it ran past ``limit`` seconds."""
    start = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-c", RUN, str(scene), str(query), engine, shape], capture_output=True,
                              text=True, check=True, cwd=ROOT, timeout=limit)
    except subprocess.TimeoutExpired:
        return None
    figures = json.loads(done.stdout)
    figures["wall"] = time.perf_counter() - start
    if engine == "oxigraph" and shape == "compact":
        start = time.perf_counter()
        command = subprocess.Popen([sys.executable, "-m", "reasoner.cli", "sparql", str(scene), str(query), "--format",
                                    "csv"], stdout=subprocess.DEVNULL, cwd=ROOT)
        _, status, usage = os.wait4(command.pid, 0)
        figures["wall"] = time.perf_counter() - start
        figures["peak_mb"] = usage.ru_maxrss / 1024
        command.returncode = os.waitstatus_to_exitcode(status)
        if command.returncode:
            raise SystemExit(f"afford sparql {scene} {query} exited with {command.returncode}")
    return figures


def sparql_section(sizes: list[int], baseline_sizes: list[int], limit: float) -> None:
    print("1. afford sparql, fresh process, objects in touching pairs (CSV answer; s, MB): the compact graph in "
          "Oxigraph, against every binding in rdflib (afford sparql before issue 11)")
    print(f"{'n':>4} {'query':<36} {'triples':>9} {'rows':>6} {'oxigraph':>9} {'build':>6} {'query':>7} {'MB':>5}"
          f"   {'triples':>9} {'rdflib':>8} {'query':>8} {'MB':>6} {'ratio':>6}")
    folder = Path(tempfile.mkdtemp(prefix="afford-bench-sparql-"))
    subprocess.run([sys.executable, "-c", RUN, str(ROOT / "scenes/scene1.json"), str(QUERIES[0]), "oxigraph", "-"],
                   capture_output=True, check=True, cwd=ROOT)  # fills the knowledge base's cache
    for n in sizes:
        scene = folder / f"pairs{n}.json"
        scene.write_text(json.dumps(pairs_scene(n)))
        for query in QUERIES:
            ox = fresh_run(scene, query, "oxigraph", limit)
            base = fresh_run(scene, query, "rdflib", limit, "all") if n in baseline_sizes else None
            if base is not None and base["rows"] != ox["rows"]:
                raise SystemExit(f"{query.name}: rdflib answers {base['rows']} rows, Oxigraph {ox['rows']}")
            line = (f"{n:>4} {query.stem:<36} {ox['triples']:>9,} {ox['rows']:>6} {ox['wall']:>9.2f} "
                    f"{ox['build']:>6.2f} {ox['query']:>7.3f} {ox['peak_mb']:>5.0f}")
            if base is not None:
                line += (f"   {base['triples']:>9,} {base['wall']:>8.2f} {base['query']:>8.2f} {base['peak_mb']:>6.0f} "
                         f"{base['wall'] / ox['wall']:>6.1f}")
            elif n in baseline_sizes:
                line += (f"   {'':>9} {'> ' + format(limit, 'g'):>8} {'':>8} {'':>6} "
                         f"{'> ' + format(limit / ox['wall'], '.0f'):>6}")
            else:
                line += "   (not run)"
            print(line, flush=True)


def facts_by_sparql(scene, engine: str) -> None:
    """The scene's facts, every object's, read by the scene queries on ``engine`` (the scene graph built first)."""
    graph = new_graph(scene_to_graph(scene), engine)
    for name in ("scene_objects", "touching", "topology"):
        queries.run(name, graph)


def facts_by_plans(scene) -> None:
    """The same facts read by the compiled plans (reasoner.facts), touching and topology asked for every object."""
    facts = read_facts(scene_statements(scene, PLAN_TERMS), scene.name)
    for obj in facts.objects:
        facts.touching(obj)
        facts.subgraphs(obj)


def timed(work, runs: int) -> float:
    work()
    start = time.perf_counter()
    for _ in range(runs):
        work()
    return (time.perf_counter() - start) / runs


def touching_scene(n: int):
    """A table with ``n`` objects on it that all touch one another."""
    objects = [SceneObject("table")] + [SceneObject(f"o{i}", on="table") for i in range(n)]
    return make_scene(f"touching {n}", objects, [(f"o{i}", f"o{j}") for i in range(n) for j in range(i + 1, n)])


def rules_section() -> None:
    from bench_reasoner import generated_scene

    print("\n2. the rule queries of a new scene (scene_objects + touching + topology, every object's; ms)")
    print(f"{'scene':<28} {'rdflib':>9} {'oxigraph':>9} {'plans':>9} {'rdflib/plans':>12}")
    for name, scene, runs in (("paper scene 2", read_scene(ROOT / "scenes/scene2.json"), 50),
                              ("200 objects", generated_scene(200), 5), ("100 objects all touching",
                                                                          touching_scene(100), 1)):
        rdflib = timed(lambda: facts_by_sparql(scene, "rdflib"), runs)
        oxigraph = timed(lambda: facts_by_sparql(scene, "oxigraph"), runs)
        plans = timed(lambda: facts_by_plans(scene), runs)
        print(f"{name:<28} {rdflib * 1000:>9.1f} {oxigraph * 1000:>9.1f} {plans * 1000:>9.1f} {rdflib / plans:>12.1f}",
              flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="20,50,100", help="numbers of objects (default 20,50,100)")
    parser.add_argument("--baseline-sizes", default="20,50",
                        help="sizes rdflib is run for (default 20,50: at 100 it needs some 4 GB)")
    parser.add_argument("--limit", type=float, default=120.0, help="seconds a baseline run may take (default 120)")
    args = parser.parse_args()
    sizes = [int(n) for n in args.sizes.split(",")]
    sparql_section(sizes, [int(n) for n in args.baseline_sizes.split(",") if n], args.limit)
    rules_section()


if __name__ == "__main__":
    os.chdir(ROOT)
    main()
