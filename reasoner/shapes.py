"""Labelled directed graphs up to renaming: which of them are the same shape, and which nodes of one graph its
symmetries exchange (its automorphism orbits), each with the renaming that shows it.

A classification asks HermiT about each shape of a scene's knowledge once (reasoner/classification.py): renaming
individuals changes no entailment, so isomorphic parts of a scene have the same answers. Nodes and edges carry a
string ``label``; networkx's Weisfeiler-Lehman hash sorts graphs into buckets (isomorphic graphs always share one)
and its VF2 matcher confirms an isomorphism within a bucket and gives the renaming, so two graphs are taken for the
same shape only when a renaming proves it.
"""

from __future__ import annotations

import warnings

import networkx as nx
from networkx.algorithms.isomorphism import DiGraphMatcher

#: Weisfeiler-Lehman rounds of the bucket hash (a finer hash only saves matcher runs; it decides nothing).
HASH_ROUNDS = 3


def _same_label(a: dict, b: dict) -> bool:
    return a["label"] == b["label"]


def isomorphism(a: nx.DiGraph, b: nx.DiGraph) -> dict | None:
    """A renaming of ``a``'s nodes onto ``b``'s that keeps every node's and edge's label, or None."""
    if a.number_of_nodes() != b.number_of_nodes() or a.number_of_edges() != b.number_of_edges():
        return None
    matcher = DiGraphMatcher(a, b, node_match=_same_label, edge_match=_same_label)
    return next(matcher.isomorphisms_iter(), None)


class Shapes:
    """Graphs collected up to isomorphism: :meth:`find` gives a graph's shape (the index of the first graph seen
    with it, its ``representative``) and the renaming of the graph onto that representative."""

    def __init__(self):
        self.representatives: list[nx.DiGraph] = []
        self._buckets: dict[str, list[int]] = {}

    def find(self, graph: nx.DiGraph) -> tuple[int, dict]:
        """The shape of ``graph`` and the renaming onto its representative (``graph`` itself if it is new)."""
        with warnings.catch_warnings():  # networkx 3.5 warns that directed graphs' hashes changed; none are kept
            warnings.simplefilter("ignore", UserWarning)
            key = nx.weisfeiler_lehman_graph_hash(graph, node_attr="label", edge_attr="label",
                                                  iterations=HASH_ROUNDS)
        bucket = self._buckets.setdefault(key, [])
        for index in bucket:
            mapping = isomorphism(graph, self.representatives[index])
            if mapping is not None:
                return index, mapping
        bucket.append(len(self.representatives))
        self.representatives.append(graph)
        return len(self.representatives) - 1, {node: node for node in graph}


def marked(graph: nx.DiGraph, marks: dict) -> nx.DiGraph:
    """A copy of ``graph`` with each node of ``marks`` labelled also by its mark (its own label kept)."""
    copy = graph.copy()
    for node, mark in marks.items():
        copy.nodes[node]["label"] = f"{mark}\n{graph.nodes[node]['label']}"
    return copy


def twins(graph: nx.DiGraph, fixed: tuple = ()) -> dict:
    """Each node's first twin (in sorted order): nodes with the same label, the same neighbours and the same edges
    to them, neither of them adjacent to the other nor in ``fixed``; swapping two twins is an automorphism."""
    first, seen = {}, {}
    for node in sorted(graph):
        if node in fixed:
            first[node] = node
            continue
        around = (graph.nodes[node]["label"],
                  frozenset((other, data["label"]) for other, data in graph.succ[node].items()),
                  frozenset((other, data["label"]) for other, data in graph.pred[node].items()))
        twin = seen.setdefault(around, node)
        first[node] = twin if twin == node or not (graph.has_edge(node, twin) or graph.has_edge(twin, node)) \
            else node
    return first


def orbits(graph: nx.DiGraph, fixed: tuple = ()) -> dict:
    """For each node of ``graph``: the first node (in sorted order) that an automorphism fixing the nodes
    ``fixed`` maps it to, and that automorphism ({node: node}); nodes with the same first node form one orbit.
    Twins (:func:`twins`) are matched by swapping them; the other nodes by networkx's matcher."""
    marks = {node: f"fixed {index}" for index, node in enumerate(fixed)}
    shapes, firsts, found = Shapes(), [], {}
    twin_of = twins(graph, fixed)
    for node in sorted(graph):
        twin = twin_of[node]
        if twin != node:  # swap the twins, then map as the first twin is mapped
            first, automorphism = found[twin]
            swap = {node: twin, twin: node}
            found[node] = (first, {key: automorphism[swap.get(key, key)] for key in graph})
            continue
        asked = {**marks, node: marks.get(node, "") + " asked"}
        index, mapping = shapes.find(marked(graph, asked))
        if index == len(firsts):
            firsts.append(node)
        found[node] = (firsts[index], mapping)
    return found
