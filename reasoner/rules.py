"""The Python rules: judge an action for a selection by binding its roles to scene objects (reasoner.bindings),
checking its precondition (keyframe 0 of its event chain) and its permitted topologies (reasoner.topology), and
saying in words why it fails.

The rules know only the binding kinds of the ontology and the meaning of T, N and A; which action uses what comes
from the ontology.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from .bindings import binding_order, candidates, counted, derived_options, effective_kind, wanted, words
from .facts import SceneFacts
from .model import ActionDefinition, RoleBinding
from .results import ActionSummary, ActionVerdict, bound_primitives, summary_of_counts
from .topology import topology_failures
from .vocabulary import DENIED, INDEPENDENT_KINDS, NEEDS_KNOWLEDGE, PERMITTED


@dataclass(frozen=True)
class Level:
    """One step of judging an action: the role ``binding`` bound at it, the pairs of roles that must then differ
    (``distinct``), the precondition cells (first role, second role, T or N) that become checkable once it is
    bound, and whether its role is ``tried`` over the scene (its candidates pass those cells by construction)."""

    binding: RoleBinding
    distinct: tuple[tuple[str, str], ...]
    cells: tuple[tuple[str, str, str], ...]
    tried: bool


_PLANS: dict[tuple[int, frozenset[str]], tuple[ActionDefinition, tuple[Level, ...]]] = {}


def plan(action: ActionDefinition, given: frozenset[str]) -> tuple[Level, ...]:
    """How to judge ``action`` for a selection that gives the roles ``given``: its roles in binding order, each
    with the checks its binding makes possible. Kept per action object (hashing a definition costs what it holds)."""
    kept = _PLANS.get((id(action), given))
    if kept is None or kept[0] is not action:  # the identity check guards against a reused id()
        if len(_PLANS) > 4096:
            _PLANS.clear()
        kept = _PLANS[id(action), given] = (action, _levels(action, given))
    return kept[1]


def _levels(action: ActionDefinition, given: frozenset[str]) -> tuple[Level, ...]:
    order = binding_order(action.bindings, given)
    independent = {b.role for b in action.bindings if b.kind in INDEPENDENT_KINDS}
    levels = []
    for index, binding in enumerate(order):
        role, before = binding.role, [b.role for b in order[:index]]
        distinct = tuple((other, role) for other in before if role in independent or other in independent)
        cells = tuple((row.first, row.second, row.precondition) for row in action.rows
                      if row.precondition != "A" and role in (row.first, row.second)
                      and {row.first, row.second} <= {role, *before})
        levels.append(Level(binding, distinct, cells, effective_kind(binding, given) in ("enumerated", "resting_on")))
    return tuple(levels)


def evaluate(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str],
             knowledge=None) -> list[ActionVerdict]:
    """Every verdict on ``action`` for the selection (``main`` and optionally ``primary``, ``secondary``): one per
    binding of its tried roles, or a single denial when no object can fill one of them. ``knowledge`` (a
    reasoner.object_knowledge.SceneKnowledge, or None) decides the knowledge preconditions of an action that needs
    knowledge; without it, or without preconditions for the action, such an action needs knowledge."""
    results: list[ActionVerdict] = []

    def judged(bindings: dict[str, str], reasons: list[str], count: int) -> None:
        verdict, reasons, held = _judgement(action, bindings, reasons, knowledge)
        primitives = bound_primitives(action.steps, bindings) if verdict == PERMITTED else ()
        results.append(ActionVerdict(action.id, action.label, verdict, bindings.copy(), reasons, primitives, held))

    _descend(action, facts, selection, knowledge, judged, collapse=False)
    return results


def tally(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str], knowledge=None) -> ActionSummary:
    """The verdicts :func:`evaluate` gives, counted: how many bindings each verdict has and how many each reason
    denies. The candidates of a role tried last are counted, not bound one by one, when they all fare alike (as
    they do unless object knowledge judges each binding)."""
    verdicts = {PERMITTED: 0, DENIED: 0, NEEDS_KNOWLEDGE: 0}
    denials: dict[str, int] = {}

    def judged(bindings: dict[str, str], reasons: list[str], count: int) -> None:
        verdict, reasons, _ = _judgement(action, bindings, reasons, knowledge)
        verdicts[verdict] += count
        for reason in dict.fromkeys(reasons):
            denials[reason] = denials.get(reason, 0) + count

    _descend(action, facts, selection, knowledge, judged, collapse=True)
    return ActionSummary(action.id, action.label, summary_of_counts(verdicts), sum(verdicts.values()),
                         verdicts[PERMITTED], verdicts[NEEDS_KNOWLEDGE], tuple(denials.items()))


def _descend(action: ActionDefinition, facts: SceneFacts, selection: dict[str, str], knowledge,
             judged: Callable[[dict[str, str], list[str], int], None], collapse: bool) -> None:
    """Bind the roles of ``action`` one after the other (see :func:`plan`), checking the precondition cells and the
    distinctness of two roles as soon as both are bound (so the work shared by many candidates is done once), and
    hand each binding with the reasons against it to ``judged`` (with ``count`` 1). With ``collapse``, bindings the
    verdict cannot tell apart come as one, with their number as ``count`` (object knowledge would judge each): the
    candidates of a role tried last (they pass their cells by construction), and the candidates of a role whose
    later roles are all its support that rest on one support and fare alike against it (:func:`_alike`)."""
    levels = plan(action, frozenset(selection))
    main, last = selection["main"], len(levels) - 1
    topology = topology_failures(action.label, action.topologies, main, facts.support.get(main),
                                 facts.subgraphs(main))
    collapse = collapse and not (action.knowledge and knowledge is not None)
    # per level: whether its role is tried and every later role is its support (support_of, relative to it)
    supported = [collapse and level.tried and index < last and all(
        later.binding.kind == "support_of" and later.binding.relative_to == level.binding.role
        for later in levels[index + 1:]) for index, level in enumerate(levels)]
    bindings: dict[str, str] = {}  # the roles bound so far (an unbound role is absent)

    def descend(index: int, failures: list[str], weight: int) -> None:
        if index == len(levels):
            judged(bindings, failures + topology, weight)
            return
        level = levels[index]
        role = level.binding.role
        if collapse and level.tried and index == last and not failures:
            first, count = counted(level.binding, level.cells, bindings, facts)
            if count:
                bindings[role] = first
                judged(bindings, topology, weight * count)
                del bindings[role]
            else:
                judged(bindings, [_nobody(action, level, bindings)] + topology, weight)
            return
        options = _options(action, level, bindings, bool(failures), facts, selection)
        groups = _alike(levels[index + 1:], role, options, facts) if supported[index] else {}
        for obj, failure in options:
            alike = groups.get(obj)
            if alike == 0:  # judged with the first of its group
                continue
            if obj is None:
                bindings.pop(role, None)
            else:
                bindings[role] = obj
            found = [failure] if failure else []
            if (level.distinct or level.cells) and not (obj is not None and level.tried):
                _check(action, level, bindings, facts, found)
            descend(index + 1, failures + found if found else failures, weight * (alike or 1))
        bindings.pop(role, None)

    descend(0, [], 1)


def _alike(later: tuple[Level, ...], role: str, options, facts: SceneFacts) -> dict[str, int]:
    """The candidates of ``role`` (``options``) whose bindings fare alike, ``later`` being only its support: those
    resting on one support that pass the later cells and distinctness against it, which are all that the later
    roles check of them (the other checks and any failure name only the support). The first of each group maps to
    the group's size, the others to 0; a candidate judged on its own is left out."""
    differ = any(role in pair for level in later for pair in level.distinct)
    relations = {relation for level in later for first, second, relation in level.cells if role in (first, second)}
    groups: dict[str, list[str]] = {}
    for obj, _ in options:
        support = facts.support.get(obj) if obj is not None else None
        if support is None or (differ and obj == support):
            continue
        if relations and relations != {"T" if support in facts.touching(obj) else "N"}:
            continue
        groups.setdefault(support, []).append(obj)
    found = {}
    for members in groups.values():
        found.update(dict.fromkeys(members[1:], 0))
        found[members[0]] = len(members)
    return found


def _judgement(action: ActionDefinition, bindings: dict[str, str], reasons: list[str],
               knowledge=None) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """The verdict on ``action`` under ``bindings`` given the touching layers' ``reasons`` against it, with the reasons
    it gives and the object knowledge that held: for an action that needs knowledge, a failing precondition denies
    it (its reason first), an unknown one leaves it needing knowledge (saying which fact is missing), and when all
    hold the touching layers decide (docs/knowledge.md)."""
    held: tuple[str, ...] = ()
    if action.knowledge:
        judged = None if knowledge is None else knowledge.judge(action.id, bindings)
        if judged is None:
            return NEEDS_KNOWLEDGE, (action.knowledge, *reasons), ()
        failing = [text for outcome, text in judged if outcome == "fails"]
        unknown = [text for outcome, text in judged if outcome == "unknown"]
        if failing:
            return DENIED, (*failing, *reasons), ()
        if unknown:
            return NEEDS_KNOWLEDGE, (action.knowledge, *unknown, *reasons), ()
        held = tuple(text for _, text in judged)
    if reasons:
        return DENIED, tuple(reasons), held
    return PERMITTED, (), held


def _check(action: ActionDefinition, level: Level, bindings: dict[str, str], facts: SceneFacts,
           failures: list[str]) -> None:
    """Append why the role bound at ``level`` breaks distinctness or a precondition cell."""
    for first, second in level.distinct:
        obj = bindings.get(first)
        if obj is not None and obj == bindings.get(second):
            failures.append(f"binding: the {words(first)} {obj} is also the {words(second)}; "
                            f"{action.label} needs them to be different objects")
    for first, second, relation in level.cells:
        a, b = bindings.get(first), bindings.get(second)
        if a is None or b is None or a == b:
            continue
        touch = b in facts.touching(a)
        if relation == "T" and not touch:
            failures.append(f"precondition: the {words(first)} {a} and the {words(second)} {b} must touch "
                            "(T), but they do not")
        elif relation == "N" and touch:
            failures.append(f"precondition: the {words(first)} {a} and the {words(second)} {b} must not "
                            "touch (N), but they do")


def _options(action: ActionDefinition, level: Level, bindings: dict[str, str], failed: bool, facts: SceneFacts,
             selection: dict[str, str]) -> list[tuple[str | None, str | None]]:
    """The objects the role of ``level`` can be bound to next, each with the failure it brings (None: none). A
    role tried over the scene is tried unless the binding has failed already (a failed binding offers nothing)."""
    binding = level.binding
    derived = derived_options(binding, bindings, facts, selection, action.label)
    if derived is not None:
        return derived
    if failed:
        return [(None, None)]
    found = candidates(binding, level.cells, bindings, facts)
    if not found:
        return [(None, _nobody(action, level, bindings))]
    return [(candidate, None) for candidate in found]


def _nobody(action: ActionDefinition, level: Level, bindings: dict[str, str]) -> str:
    """Why no object of the scene can fill the role tried at ``level``."""
    binding = level.binding
    return (f"binding: no object in the scene can be the {words(binding.role)} of {action.label}: it must be "
            + " and ".join(wanted(binding, level.cells, bindings)))
