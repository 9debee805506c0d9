"""The facts the rules work on, read from a scene's triples with the queries of ``queries/`` (compiled into plans,
reasoner.query_plans): who rests on what, read for the whole scene; who touches an object and an object's topology
(the reduction of Fig. 4), read for one object when the rules first ask, so that they cost what its neighbours cost."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Iterable

from .query_plans import TripleIndex, Lit, run_plan
from .topology import Subgraph


@dataclass(frozen=True)
class SceneFacts:
    """A scene's objects (hand excluded; ``members`` as a set), its hand, the supports and the objects resting on
    each object, read at once; touching neighbours and subgraphs asked per object (:meth:`touching`,
    :meth:`subgraphs`), each read once."""

    scene: str
    objects: tuple[str, ...]
    hand: str
    support: dict[str, str]
    resting_on: dict[str, tuple[str, ...]]
    index: TripleIndex = field(repr=False, compare=False)
    members: frozenset[str] = field(repr=False, compare=False)  # the objects, as a set
    _touching: dict = field(default_factory=dict, repr=False, compare=False)
    _subgraphs: dict = field(default_factory=dict, repr=False, compare=False)
    _derived: dict = field(default_factory=dict, repr=False, compare=False)  # what the rules derive, once per scene

    def touching(self, obj: str) -> frozenset[str]:
        """The ids of the objects that touch ``obj`` (queries/touching.rq with ?a bound)."""
        found = self._touching.get(obj)
        if found is None:
            found = self._touching[obj] = frozenset(row["b"].value for row in
                                                    run_plan("touching", self.index, a=Lit(obj)))
        return found

    def touching_their_support(self) -> frozenset[str]:
        """The objects that touch the object they rest on."""
        return frozenset().union(*self.resting_and_touching("T").values())

    def resting_and_touching(self, relation: str | None) -> dict[str, frozenset[str]]:
        """Per object on which something rests, the objects resting on it that touch it (``relation`` "T"), that do
        not ("N") or all of them (None), read once per relation; an object with none is left out."""
        key = ("resting on", relation)
        found = self._derived.get(key)
        if found is None:
            found = {}
            for support, resting in self.resting_on.items():
                kept = frozenset(resting)
                if relation == "T":
                    kept &= self.touching(support)
                elif relation == "N":
                    kept -= self.touching(support)
                if kept:
                    found[support] = kept
            self._derived[key] = found
        return found

    def subgraphs(self, main: str) -> tuple[Subgraph, ...] | None:
        """The subgraphs of Fig. 4 around ``main`` in the order of the neighbours' ids (queries/topology.rq with
        ?main bound), or None when it rests on nothing."""
        if main not in self._subgraphs:
            rows = run_plan("topology", self.index, main=Lit(main))
            self._subgraphs[main] = tuple(sorted(
                (Subgraph(row["neighbour"].value if "neighbour" in row else None, int(row["type"].value))
                 for row in rows), key=lambda s: s.neighbour or "")) or None
        return self._subgraphs[main]


def read_facts(triples: Iterable[tuple], scene_name: str) -> SceneFacts:
    """Index a scene's triples (plan terms: reasoner.scene.scene_statements with reasoner.query_plans.PLAN_TERMS) and
    read its objects and supports (queries/scene_objects.rq)."""
    index = TripleIndex(triples)
    rows = run_plan("scene_objects", index)
    ids = {row["object"]: row["id"].value for row in rows}
    objects, hand, support = set(), None, {}
    for row in rows:
        if row["hand"].value == "true":
            hand = ids[row["object"]]
        else:
            objects.add(ids[row["object"]])
        if "support" in row:
            support[ids[row["object"]]] = ids[row["support"]]
    resting: dict[str, list[str]] = defaultdict(list)
    for child, parent in sorted(support.items()):
        resting[parent].append(child)
    return SceneFacts(scene_name, tuple(sorted(objects)), hand, support,
                      {key: tuple(value) for key, value in resting.items()}, index, frozenset(objects))
