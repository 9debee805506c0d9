"""The Python rules: judge an action for a selection by binding its roles to scene objects (reasoner.bindings),
checking its precondition (keyframe 0 of its event chain) and its permitted topologies (reasoner.topology), and
saying in words why it fails.

The rules know only the binding kinds of the ontology and the meaning of T, N and A; which action uses what comes
from the ontology.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

from .bindings import binding_order, candidates, derived_options, effective_kind, words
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


@lru_cache(maxsize=1024)
def plan(action: ActionDefinition, given: frozenset[str]) -> tuple[Level, ...]:
    """How to judge ``action`` for a selection that gives the roles ``given``: its roles in binding order, each
    with the checks its binding makes possible."""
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
    hand each binding with the reasons against it to ``judged`` (with ``count`` 1). With ``collapse``, the
    candidates of a role tried last come as one binding with their number as ``count`` when the verdict cannot
    tell them apart (they pass their cells by construction; object knowledge would judge each)."""
    levels = plan(action, frozenset(selection))
    main = selection["main"]
    topology = topology_failures(action.label, action.topologies, main, facts.support.get(main),
                                 facts.subgraphs(main))
    collapse = collapse and not (action.knowledge and knowledge is not None)
    bindings: dict[str, str] = {}  # the roles bound so far (an unbound role is absent)

    def descend(index: int, failures: list[str]) -> None:
        if index == len(levels):
            judged(bindings, failures + topology, 1)
            return
        level = levels[index]
        options = _options(action, level, bindings, bool(failures), facts, selection)
        if collapse and level.tried and index == len(levels) - 1 and options[0][0] is not None:
            bindings[level.binding.role] = options[0][0]
            judged(bindings, failures + topology, len(options))
            del bindings[level.binding.role]
            return
        for obj, failure in options:
            if obj is None:
                bindings.pop(level.binding.role, None)
            else:
                bindings[level.binding.role] = obj
            found = [failure] if failure else []
            if (level.distinct or level.cells) and not (obj is not None and level.tried):
                _check(action, level, bindings, facts, found)
            descend(index + 1, failures + found if found else failures)
        bindings.pop(level.binding.role, None)

    descend(0, [])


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
    found, wanted = candidates(binding, level.cells, bindings, facts)
    if not found:
        return [(None, f"binding: no object in the scene can be the {words(binding.role)} of {action.label}: it "
                       "must be " + " and ".join(wanted))]
    return [(candidate, None) for candidate in found]
