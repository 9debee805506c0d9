"""Which of a set of statements clash: a minimal subset that is inconsistent on its own, found with a consistency
test and nothing else (the test is a reasoner run, so the search counts its runs and gives up past a budget).

Written here because no library at hand explains an inconsistency: owlready2 runs HermiT as a yes-or-no check,
and the OWL API's explanation module is not packaged for Python. The search is Junker's QuickXplain (AAAI 2004),
which needs O(k log(n/k)) tests for a conflict of k out of n statements.
"""

from __future__ import annotations

from typing import Callable, Hashable, Sequence, TypeVar

Statement = TypeVar("Statement", bound=Hashable)


class OutOfTests(Exception):
    """The consistency tests a search may run are spent."""


def minimal_conflict(statements: Sequence[Statement], consistent: Callable[[list[Statement]], bool],
                     budget: int = 32, known_inconsistent: bool = False) -> list[Statement] | None:
    """A subset of ``statements`` that ``consistent`` refuses and whose every proper subset it accepts (in the order
    of ``statements``), or None if all of them together are consistent (not tested if ``known_inconsistent``);
    OutOfTests after ``budget`` tests."""
    left = [budget]

    def test(subset: list[Statement]) -> bool:
        if left[0] == 0:
            raise OutOfTests(f"no conflict found in {budget} consistency tests")
        left[0] -= 1
        return consistent(subset)

    statements = list(statements)
    if not known_inconsistent and test(statements):
        return None
    order = {statement: index for index, statement in enumerate(statements)}

    def search(background: list, added: bool, candidates: list) -> list:
        if added and not test(background):
            return []
        if len(candidates) == 1:
            return candidates
        half = len(candidates) // 2
        first, second = candidates[:half], candidates[half:]
        from_second = search(background + first, bool(first), second)
        from_first = search(background + from_second, bool(from_second), first)
        return from_first + from_second

    return sorted(search([], False, statements), key=order.__getitem__) if statements else []
