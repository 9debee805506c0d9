"""The Python rules: bind an action's roles to scene objects, check its precondition (keyframe 0 of its event
chain) and its permitted topologies, and say in words why it fails.

The rules know only the binding kinds of the ontology (the_hand, selected, enumerated, support_of, resting_on,
created_by_action) and the meaning of T, N and A; which action uses what comes from the ontology.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

from .facts import SceneFacts, Subgraph
from .model import ActionDefinition, RoleBinding

PERMITTED, DENIED, NEEDS_KNOWLEDGE = "permitted", "denied", "needs_knowledge"


@dataclass(frozen=True)
class Evaluation:
    """One verdict on an action under one binding of its roles (roles that could not be bound are absent)."""

    action: ActionDefinition
    verdict: str
    bindings: dict[str, str]
    reasons: tuple[str, ...]


@dataclass
class _Branch:
    bindings: dict[str, str | None] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def extended(self, role: str, obj: str | None, failure: str | None = None) -> "_Branch":
        failures = self.failures + [failure] if failure else list(self.failures)
        return _Branch({**self.bindings, role: obj}, failures)


def evaluate(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str]) -> list[Evaluation]:
    """Every verdict on ``action`` for the selection (``main`` and optionally ``primary``, ``secondary``): one per
    binding of its enumerated roles, or a single denial when no object can fill one of them."""
    branches = [_Branch()]
    for binding in binding_order(action, frozenset(selection)):
        branches = [new for branch in branches for new in _bind(action, binding, branch, facts, selection)]
    return [_judge(action, branch, facts, selection["main"]) for branch in branches]


# Bind the hand and the given selection first, then what derives from them, then what is tried over the
# scene, so that every enumerated candidate is checked against all the roles bound before it.
_PRIORITY = {"the_hand": 0, "selected": 1, "created_by_action": 1, "support_of": 2, "resting_on": 3,
             "enumerated": 4}


@lru_cache(maxsize=1024)
def binding_order(action: ActionDefinition, given: frozenset[str]) -> tuple[RoleBinding, ...]:
    """The action's role bindings in binding order, for a selection that gives the roles in ``given``."""
    def priority(binding: RoleBinding) -> tuple[int, str]:
        kind = binding.kind
        if kind == "selected" and binding.role not in given:
            kind = "enumerated"
        return _PRIORITY[kind], binding.role

    placed: list[RoleBinding] = []
    waiting = sorted(action.bindings, key=priority)
    while waiting:  # action.bindings is acyclic (checked when the ontology is read), so this ends
        ready = next(b for b in waiting if b.relative_to is None or b.relative_to in {p.role for p in placed})
        placed.append(ready)
        waiting.remove(ready)
    return tuple(placed)


def _bind(action: ActionDefinition, binding: RoleBinding, branch: _Branch, facts: SceneFacts,
          selection: dict[str, str]) -> list[_Branch]:
    role, kind = binding.role, binding.kind
    if kind == "the_hand":
        return [branch.extended(role, facts.hand)]
    if kind == "created_by_action":
        return [branch.extended(role, None)]
    if kind == "selected" and role in selection:
        return [branch.extended(role, selection[role])]
    if kind == "support_of":
        start = branch.bindings.get(binding.relative_to)
        if start is None:  # the role it derives from is unbound; that failure is reported already
            return [branch.extended(role, None)]
        support = facts.support.get(start)
        if support is None:
            return [branch.extended(role, None, (
                f"binding: the {_words(binding.relative_to)} {start} rests on nothing, so {action.label} has no "
                f"{_words(role)} (the object the {_words(binding.relative_to)} rests on)"))]
        return [branch.extended(role, support)]
    # enumerated, resting_on, or selected without a selection: try every object that fits, unless the branch
    # has failed already (a failed branch offers no binding to try)
    if branch.failures:
        return [branch.extended(role, None)]
    candidates, wanted = _candidates(action, binding, branch, facts)
    if not candidates:
        return [branch.extended(role, None, (
            f"binding: no object in the scene can be the {_words(role)} of {action.label}: it must be "
            + " and ".join(wanted)))]
    return [branch.extended(role, candidate) for candidate in candidates]


def _candidates(action: ActionDefinition, binding: RoleBinding, branch: _Branch,
                facts: SceneFacts) -> tuple[list[str], list[str]]:
    """The objects that can fill an enumerated role given the roles bound so far, and what they must be."""
    role = binding.role
    wanted = []
    if binding.kind == "resting_on":
        start = branch.bindings.get(binding.relative_to)
        pool = set(facts.resting_on.get(start, ())) if start is not None else set()
        wanted.append(f"an object resting on the {_words(binding.relative_to)} {start}")
    else:
        pool = set(facts.objects)
        wanted.append("another object than those already bound")
    pool -= {obj for obj in branch.bindings.values() if obj is not None}
    for row in action.rows:
        if role not in (row.first, row.second) or row.precondition == "A" or row.first == row.second:
            continue
        other_role = row.second if row.first == role else row.first
        other = branch.bindings.get(other_role)
        if other is None:  # not bound yet (or unbound): checked when it is bound, or not at all
            continue
        near = facts.touching.get(other, frozenset())
        if row.precondition == "T":
            pool &= near
            wanted.append(f"touching the {_words(other_role)} {other}")
        else:
            pool -= near
            wanted.append(f"not touching the {_words(other_role)} {other}")
    return sorted(pool), wanted


def _judge(action: ActionDefinition, branch: _Branch, facts: SceneFacts, main: str) -> Evaluation:
    failures = list(branch.failures)
    bound = {role: obj for role, obj in branch.bindings.items() if obj is not None}
    clashes = set()
    roles = [role for role in action.roles if role in bound]
    for i, role in enumerate(roles):
        for other in roles[i + 1:]:
            # Roles derived through the support relation may share an object (two objects on one table);
            # a role taken from the selection or the scene must be an object of its own.
            if bound[role] == bound[other] and (_independent(action, role) or _independent(action, other)):
                failures.append(f"binding: the {_words(other)} {bound[other]} is also the {_words(role)}; "
                                f"{action.label} needs them to be different objects")
                clashes.add(bound[role])
    for row in action.rows:
        a, b = bound.get(row.first), bound.get(row.second)
        if a is None or b is None or row.precondition == "A" or a in clashes or b in clashes:
            continue
        touch = facts.touches(a, b)
        if row.precondition == "T" and not touch:
            failures.append(f"precondition: the {_words(row.first)} {a} and the {_words(row.second)} {b} must touch "
                            "(T), but they do not")
        elif row.precondition == "N" and touch:
            failures.append(f"precondition: the {_words(row.first)} {a} and the {_words(row.second)} {b} must not "
                            "touch (N), but they do")
    failures.extend(topology_failures(action, facts, main))
    if action.knowledge:
        return Evaluation(action, NEEDS_KNOWLEDGE, bound, (action.knowledge, *failures))
    return Evaluation(action, DENIED if failures else PERMITTED, bound, tuple(failures))


def _independent(action: ActionDefinition, role: str) -> bool:
    return action.binding(role).kind in ("the_hand", "selected", "enumerated")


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
