"""Reasoning on a new scene at camera rate (issue 11, item 5), each figure beside a baseline run in the same process.

    python benchmarks/bench_camera.py [--frames N]

1. A new scene (a Scene made by make_scene from a perceived frame's objects and contacts, its facts read afresh)
   and every action decided for one main, at 50 and 200 objects (targets: under 5 ms and 15 ms): reasoner.analysis.
   summarise (a verdict and the counts of bindings per action; the bindings listed, ``analyse``, beside it).
   Baseline: the same decisions written as SPARQL rules on Oxigraph, one query per action generated from the action
   definitions the ontology gives (the roles as variables bound as the binding kinds say, FILTERs for distinct
   objects, the precondition cells as (NOT) EXISTS of aff:touches, the permitted topologies as the subgraphs of
   Fig. 4 that must not exist), the scene's triples loaded into a new store per frame. Both must agree on every
   verdict and on the number of permitted bindings of every action that needs no knowledge.
2. ``analyse_all`` on 1,000 objects, summarised (target: under 2 s). Baseline: every binding listed (``analyse``),
   measured on some mains and scaled to all of them.
3. One main's topology among 300 objects that all touch each other (target: under 5 ms), the scene's facts read
   before (its triples indexed, its objects and supports). Baseline: queries/topology.rq on Oxigraph with ?main
   bound, the graph loaded before.
4. The cost of a warm call before the rules run (the arguments and the selection checked, the scene's facts and
   object knowledge found in their caches) on a scene of 10,000 objects against one of 10 (target: no growth with
   the scene). Baseline: hashing the scene's value, which every call paid before (the caches are keyed by the
   scene; its hash is now kept).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pyoxigraph as ox

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_reasoner import generated_scene  # noqa: E402
from reasoner.analysis import _prepared, analyse, analyse_all, summarise  # noqa: E402
from reasoner.bindings import effective_kind  # noqa: E402
from reasoner.engine import OXIGRAPH_TERMS  # noqa: E402
from reasoner.facts import read_facts  # noqa: E402
from reasoner.knowledge import load_knowledge_base  # noqa: E402
from reasoner.queries import query_text  # noqa: E402
from reasoner.query_plans import PLAN_TERMS  # noqa: E402
from reasoner.rules import plan  # noqa: E402
from reasoner.scene import SceneObject, make_scene, scene_namespace, scene_statements  # noqa: E402
from reasoner.vocabulary import AFF, DENIED, NEEDS_KNOWLEDGE, PERMITTED  # noqa: E402

MAIN = "object_1"
GIVEN = frozenset({"main"})
MAIN_IRI = "urn:the-main"  # in a rule's text, the main's IRI


def sparql_rule(action) -> str:
    """The decision on ``action`` for a main given alone (MAIN_IRI, replaced by the main's IRI) as one SPARQL query
    counting the bindings its touching layers permit."""
    levels = plan(action, GIVEN)
    created = {level.binding.role for level in levels if level.binding.kind == "created_by_action"}
    neighbour = ("?main aff:touches ?n . FILTER(?n != ?main_rests_on && ?n != ?main) "
                 "FILTER NOT EXISTS { ?n a aff:Hand }")
    # a main that rests on nothing has no topology
    lines = [f"VALUES ?main {{ <{MAIN_IRI}> }}", "?main aff:restsOn ?main_rests_on ."]
    if 1 not in action.topologies:
        lines.append(f"FILTER EXISTS {{ {neighbour} }}")
    if 2 not in action.topologies:
        lines.append(f"FILTER NOT EXISTS {{ {neighbour} ?n aff:touches ?main_rests_on }}")
    if 3 not in action.topologies:
        lines.append(f"FILTER NOT EXISTS {{ {neighbour} FILTER NOT EXISTS {{ ?n aff:touches ?main_rests_on }} }}")
    bound: list[str] = []
    for level in levels:
        binding, role = level.binding, f"?{level.binding.role}"
        kind = effective_kind(binding, GIVEN)
        if kind in ("created_by_action", "selected"):  # nothing in the scene; the main, substituted
            bound += [] if kind == "created_by_action" else [role]
            continue
        lines.append({"the_hand": f"{role} a aff:Hand .", "enumerated": f"{role} a aff:SceneObject .",
                      "support_of": f"?{binding.relative_to} aff:restsOn {role} .",
                      "resting_on": f"{role} aff:restsOn ?{binding.relative_to} ."}[kind])
        pairs = [(role, other) for other in bound] if level.tried else \
            [(f"?{a}", f"?{b}") for a, b in level.distinct if created.isdisjoint((a, b))]
        lines += [f"FILTER({a} != {b})" for a, b in pairs]
        for first, second, relation in level.cells:
            if created.isdisjoint((first, second)):
                test = "EXISTS" if relation == "T" else "NOT EXISTS"
                lines.append(f"FILTER(?{first} = ?{second} || {test} {{ ?{first} aff:touches ?{second} }})")
        bound.append(role)
    body = "\n  ".join(lines)
    return f"PREFIX aff: <{AFF}>\nSELECT (COUNT(*) AS ?n) WHERE {{\n  {body}\n}}"


def oxigraph_decisions(rules: dict, scene, main: str) -> dict[str, tuple[str, int]]:
    """The baseline: the scene loaded into a new Oxigraph store and every action's rule run for ``main``; per action
    its verdict and its number of permitted bindings."""
    store = ox.Store()
    store.extend(ox.Quad(s, p, o) for s, p, o in scene_statements(scene, OXIGRAPH_TERMS))
    iri = f"{scene_namespace(scene.name)}{main}"
    decided = {}
    for action, text in rules.items():
        count = int(next(iter(store.query(text.replace(MAIN_IRI, iri))))["n"].value)
        verdict = NEEDS_KNOWLEDGE if action.knowledge else PERMITTED if count else DENIED
        decided[action.id] = verdict, 0 if action.knowledge else count
    return decided


def ours(summary) -> dict[str, tuple[str, int]]:
    """The reasoner's decisions in the baseline's form: per action its verdict and its number of permitted bindings."""
    return {entry.action: (entry.verdict, entry.permitted) for entry in summary.actions}


def frames(objects, touching, count: int) -> list:
    """The objects and contacts of ``count`` frames, each of which becomes a new Scene (its own name)."""
    return [(f"frame {i}", objects, touching) for i in range(count)]


@dataclass(frozen=True)
class Timing:
    """Seconds over several runs: the median, and the best (the least touched by other jobs on the machine)."""

    median: float
    best: float


def timed(function, items) -> tuple[Timing, object]:
    """The times of ``function`` over ``items``, and its last result."""
    times, result = [], None
    for item in items:
        start = time.perf_counter()
        result = function(item)
        times.append(time.perf_counter() - start)
    return Timing(statistics.median(times), min(times)), result


def report(name: str, this: Timing, target: float | None, baseline: Timing, what: str) -> None:
    """One figure, its median against its target, beside the baseline's (best times in parentheses)."""
    scale, unit = (1e6, "µs") if this.median < 1e-4 else (1e3, "ms") if this.median < 0.5 else (1.0, "s")
    shown = [f"{t.median * scale:,.2f}" + (f" (best {t.best * scale:,.2f})" if t.best != t.median else "")
             for t in (this, baseline)]
    goal = "" if target is None else \
        f" (target {target * scale:g} {unit}: {'met' if this.median < target else 'NOT met'})"
    print(f"{name}: {shown[0]} {unit}{goal}; baseline ({what}) {shown[1]} {unit}, "
          f"ratio baseline/this = {baseline.median / this.median:.1f}")


def new_scene_figures(kb, count: int) -> None:
    rules = {action: sparql_rule(action) for action in kb.actions}
    for n, target in ((50, 0.005), (200, 0.015)):
        base = generated_scene(n)
        objects = [obj for obj in base.objects if not obj.hand]
        # a warm-up frame each (the first Oxigraph store, the first plans' orders)
        summarise(kb, make_scene("warm-up", objects, base.touching), MAIN)
        oxigraph_decisions(rules, make_scene("warm-up", objects, base.touching), MAIN)
        seconds, summary = timed(lambda frame: summarise(kb, make_scene(*frame), MAIN),
                                 frames(objects, base.touching, count))
        listed, analysis = timed(lambda frame: analyse(kb, make_scene(*frame), MAIN),
                                 frames(objects, base.touching, count))
        baseline, theirs = timed(lambda frame: oxigraph_decisions(rules, make_scene(*frame), MAIN),
                                 frames(objects, base.touching, max(count // 4, 5)))
        if ours(summary) != theirs:
            differ = sorted(k for k in theirs if ours(summary)[k] != theirs[k])
            raise SystemExit(f"the SPARQL rules decide otherwise for {differ}")
        report(f"1. new {n}-object scene, every action for one main ({len(summary.actions)} actions, "
               f"{sum(entry.bindings for entry in summary.actions)} bindings)", seconds, target, baseline,
               "SPARQL rules on Oxigraph")
        print(f"   the same with every binding listed (analyse, {len(analysis.actions)} entries): "
              f"{listed.median * 1e3:.2f} ms (best {listed.best * 1e3:.2f})")


def analyse_all_figure(kb) -> None:
    scene = generated_scene(1000)
    start = time.perf_counter()
    summaries = list(analyse_all(kb, scene, summarised=True))
    seconds = time.perf_counter() - start
    sample = 20  # listing every binding takes some 0.1 s a main: measured on 20, scaled to all
    start = time.perf_counter()
    for index, _ in zip(range(sample), analyse_all(kb, scene)):
        pass
    baseline = (time.perf_counter() - start) * len(summaries) / sample
    report(f"2. analyse_all, 1,000 objects, summarised ({sum(s.bindings for a in summaries for s in a.actions):,} "
           "bindings)", Timing(seconds, seconds), 2.0, Timing(baseline, baseline),
           f"every binding listed, {sample} mains scaled")


def mutual_scene(n: int = 300):
    """A table with ``n - 1`` objects on it that all touch each other."""
    objects = [SceneObject("table")] + [SceneObject(f"object_{i}", on="table") for i in range(1, n)]
    pairs = [(f"object_{i}", f"object_{j}") for i in range(1, n) for j in range(i + 1, n)]
    return make_scene(f"mutual {n}", objects, pairs)


def topology_figure() -> None:
    scene = mutual_scene()
    triples = list(scene_statements(scene, PLAN_TERMS))
    facts = [read_facts(triples, scene.name) for _ in range(9)]  # each asked once: nothing cached
    seconds, subgraphs = timed(lambda fresh: fresh.subgraphs(MAIN), facts)
    store = ox.Store()
    store.extend(ox.Quad(s, p, o) for s, p, o in scene_statements(scene, OXIGRAPH_TERMS))
    text = query_text("topology")
    main = {ox.Variable("main"): ox.Literal(MAIN)}
    baseline, rows = timed(lambda _: list(store.query(text, substitutions=main)), range(5))
    assert len(rows) == len(subgraphs) == 298
    report("3. one main's topology among 300 mutually touching objects (298 subgraphs)",
           seconds, 0.005, baseline, "topology.rq on Oxigraph, graph loaded before")


def per_call_figure(kb) -> None:
    def warm(scene) -> Timing:
        selection = (MAIN, "object_2", "object_3")
        analyse(kb, scene, *selection)
        return timed(lambda _: _prepared(kb, scene, *selection, False), range(2000))[0]

    small, large = generated_scene(10), generated_scene(10_000)
    seconds = warm(large)
    value = (large.name, large.objects, large.touching, large.comment, large.clouds)
    hashing = timed(lambda _: hash(value), range(50))[0]
    report(f"4. the cost of a warm call before the rules, 10,000 objects (10 objects: {warm(small).median * 1e6:.1f} "
           "µs)",
           seconds, None, hashing, "hashing the scene's value, as every call did before")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="new scenes per figure of point 1 (default 60)")
    args = parser.parse_args()
    kb = load_knowledge_base()
    new_scene_figures(kb, args.frames)
    analyse_all_figure(kb)
    topology_figure()
    per_call_figure(kb)


if __name__ == "__main__":
    main()
