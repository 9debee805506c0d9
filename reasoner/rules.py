"""The Python rules: bind an action's roles to scene objects, check its precondition (keyframe 0 of its event
chain) and its permitted topologies, and say in words why it fails.

The rules know only the binding kinds of the ontology (the_hand, selected, enumerated, support_of, resting_on,
created_by_action) and the meaning of T, N and A; which action uses what comes from the ontology. Two rules
are the reasoner's own (docs/reasoning.md): a role taken from the selection, tried over the scene or bound to
the hand must be an object of its own, while roles derived through the support relation may share an object
(two objects on one table); and a failed binding is not tried further over the scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple

from .facts import SceneFacts, Subgraph
from .model import ActionDefinition, RoleBinding

PERMITTED, DENIED, NEEDS_KNOWLEDGE = "permitted", "denied", "needs_knowledge"

# The binding kinds (aff:BindingKind) the rules implement, with the order they are bound in: the hand and the given
# selection first, then what derives from them, then what is tried over the scene, so that every enumerated
# candidate is checked against all the roles bound before it.
BINDING_KINDS = {"the_hand": 0, "selected": 1, "created_by_action": 1, "support_of": 2, "resting_on": 3,
                 "enumerated": 4}
RELATIVE_KINDS = ("support_of", "resting_on")  # derived from the role named by aff:relativeTo
INDEPENDENT_KINDS = ("the_hand", "selected", "enumerated")  # must be objects of their own


class Evaluation(NamedTuple):
    """One verdict on an action under one binding of its roles (roles that could not be bound are absent)."""

    action: ActionDefinition
    verdict: str
    bindings: dict[str, str]
    reasons: tuple[str, ...]


def evaluate(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str]) -> list[Evaluation]:
    """Every verdict on ``action`` for the selection (``main`` and optionally ``primary``, ``secondary``): one per
    binding of its enumerated roles, or a single denial when no object can fill one of them.

    Roles are bound one after the other (in the order of BINDING_KINDS); the precondition cells and the
    distinctness of two roles are checked as soon as both are bound, so the work shared by many candidates is
    done once.
    """
    plan = _plan(action, frozenset(selection))
    topology = topology_failures(action, facts, selection["main"])
    results: list[Evaluation] = []
    bindings: dict[str, str] = {}  # the roles bound so far (an unbound role is absent)

    def descend(level: int, failures: list[str]) -> None:
        if level == len(plan.order):
            bound = bindings.copy()
            reasons = failures + topology
            if action.knowledge:
                results.append(Evaluation(action, NEEDS_KNOWLEDGE, bound, (action.knowledge, *reasons)))
            else:
                results.append(Evaluation(action, DENIED if reasons else PERMITTED, bound, tuple(reasons)))
            return
        binding, checks = plan.order[level], plan.checks[level]
        for obj, failure in _options(action, binding, checks[1], bindings, bool(failures), facts, selection):
            if obj is None:
                bindings.pop(binding.role, None)
            else:
                bindings[binding.role] = obj
            found = [failure] if failure else []
            # a candidate tried over the scene was chosen to pass these checks (see _candidates)
            if checks != _NO_CHECKS and not (obj is not None and level in plan.tried):
                _check(action, checks, bindings, facts, found)
            descend(level + 1, failures + found if found else failures)
        bindings.pop(binding.role, None)

    descend(0, [])
    return results


@dataclass(frozen=True)
class _Plan:
    """How to judge an action for a selection that gives certain roles: the order in which its roles are bound
    and, per binding level, the role pairs that must differ and the precondition cells (T or N) that become
    checkable once that role is bound."""

    order: tuple[RoleBinding, ...]
    checks: tuple[tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str, str], ...]], ...]
    tried: frozenset[int]  # the levels whose role is tried over the scene


_NO_CHECKS = ((), ())


@lru_cache(maxsize=1024)
def _plan(action: ActionDefinition, given: frozenset[str]) -> _Plan:
    def kind(binding: RoleBinding) -> str:
        return "enumerated" if binding.kind == "selected" and binding.role not in given else binding.kind

    placed: list[RoleBinding] = []
    waiting = sorted(action.bindings, key=lambda b: (BINDING_KINDS[kind(b)], b.role))
    while waiting:  # action.bindings is acyclic (checked when the ontology is read), so this ends
        ready = next(b for b in waiting if b.relative_to is None or b.relative_to in {p.role for p in placed})
        placed.append(ready)
        waiting.remove(ready)
    independent = {b.role for b in action.bindings if b.kind in INDEPENDENT_KINDS}
    checks = []
    for level, binding in enumerate(placed):
        role, before = binding.role, [b.role for b in placed[:level]]
        distinct = tuple((other, role) for other in before if role in independent or other in independent)
        cells = tuple((row.first, row.second, row.precondition) for row in action.rows
                      if row.precondition != "A" and role in (row.first, row.second)
                      and {row.first, row.second} <= {role, *before})
        checks.append((distinct, cells))
    tried = frozenset(level for level, b in enumerate(placed) if kind(b) in ("enumerated", "resting_on"))
    return _Plan(tuple(placed), tuple(checks), tried)


def _check(action: ActionDefinition, checks, bindings: dict[str, str], facts: SceneFacts,
           failures: list[str]) -> None:
    """Append why the newly bound role breaks distinctness or a precondition cell."""
    distinct, cells = checks
    for first, second in distinct:
        obj = bindings.get(first)
        if obj is not None and obj == bindings.get(second):
            failures.append(f"binding: the {_words(first)} {obj} is also the {_words(second)}; "
                            f"{action.label} needs them to be different objects")
    touching = facts.touching
    for first, second, relation in cells:
        a, b = bindings.get(first), bindings.get(second)
        if a is None or b is None or a == b:
            continue
        touch = b in touching.get(a, ())
        if relation == "T" and not touch:
            failures.append(f"precondition: the {_words(first)} {a} and the {_words(second)} {b} must touch "
                            "(T), but they do not")
        elif relation == "N" and touch:
            failures.append(f"precondition: the {_words(first)} {a} and the {_words(second)} {b} must not "
                            "touch (N), but they do")


def _options(action: ActionDefinition, binding: RoleBinding, cells, bindings: dict[str, str], failed: bool,
             facts: SceneFacts, selection: dict[str, str]) -> list[tuple[str | None, str | None]]:
    """The objects a role can be bound to next, each with the failure it brings (None: none); ``cells`` are the
    precondition cells that become checkable once it is bound (see _Plan)."""
    role, kind = binding.role, binding.kind
    if kind == "the_hand":
        return [(facts.hand, None)]
    if kind == "created_by_action":
        return [(None, None)]
    if kind == "selected" and role in selection:
        return [(selection[role], None)]
    if kind == "support_of":
        start = bindings.get(binding.relative_to)
        if start is None:  # the role it derives from is unbound; that failure is reported already
            return [(None, None)]
        support = facts.support.get(start)
        if support is None:
            return [(None, f"binding: the {_words(binding.relative_to)} {start} rests on nothing, so {action.label} "
                           f"has no {_words(role)} (the object the {_words(binding.relative_to)} rests on)")]
        return [(support, None)]
    # enumerated, resting_on, or selected without a selection: try every object that fits, unless the binding
    # has failed already (a failed binding offers nothing to try)
    if failed:
        return [(None, None)]
    candidates, wanted = _candidates(binding, cells, bindings, facts)
    if not candidates:
        return [(None, f"binding: no object in the scene can be the {_words(role)} of {action.label}: it must be "
                       + " and ".join(wanted))]
    return [(candidate, None) for candidate in candidates]


def _candidates(binding: RoleBinding, cells, bindings: dict[str, str],
                facts: SceneFacts) -> tuple[list[str], list[str]]:
    """The objects that can fill an enumerated role given the roles bound so far and the precondition ``cells``
    that its binding makes checkable, and what they must be."""
    role = binding.role
    wanted = []
    if binding.kind == "resting_on":
        start = bindings.get(binding.relative_to)
        pool = set(facts.resting_on.get(start, ())) if start is not None else set()
        wanted.append(f"an object resting on the {_words(binding.relative_to)} {start}")
    else:
        pool = set(facts.objects)
        wanted.append("another object than those already bound")
    pool -= set(bindings.values())
    for first, second, relation in cells:
        other_role = second if first == role else first
        other = bindings.get(other_role)
        if other is None:  # unbound (or the role itself, in a row of the role with itself): not a constraint here
            continue
        near = facts.touching.get(other, frozenset())
        if relation == "T":
            pool &= near
            wanted.append(f"touching the {_words(other_role)} {other}")
        else:
            pool -= near
            wanted.append(f"not touching the {_words(other_role)} {other}")
    return sorted(pool), wanted


def topology_failures(action: ActionDefinition, facts: SceneFacts, main: str) -> list[str]:
    """Why the main object's subgraphs (Fig. 4) are not all of a topology the action permits; empty if they are."""
    permits = ", ".join(str(n) for n in sorted(action.topologies))
    subgraphs = facts.topology.get(main)
    if subgraphs is None:
        return [f"topology: the main {main} rests on nothing, and every topology of Fig. 4 has a support"]
    support = facts.support[main]
    failures = []
    for subgraph in subgraphs:
        if subgraph.type in action.topologies:
            continue
        failures.append(f"topology: {describe_subgraph(main, support, subgraph)}, which {action.label} does not "
                        f"permit (it permits topology {permits})")
    return failures


def describe_subgraph(main: str, support: str, subgraph: Subgraph) -> str:
    """One subgraph of Fig. 4 in words, e.g. 'the main cup touches box, which also touches its support table'."""
    if subgraph.type == 1:
        return f"the main {main} touches only its support {support} (topology 1)"
    if subgraph.type == 2:
        return (f"the main {main} touches {subgraph.neighbour}, which also touches its support {support} "
                "(topology 2)")
    return (f"the main {main} touches {subgraph.neighbour}, which does not touch its support {support} "
            "(topology 3, as in a tower)")


def _words(role: str | None) -> str:
    return (role or "").replace("_", " ")
