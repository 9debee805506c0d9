"""reasoner.conflicts: a minimal inconsistent subset found with a consistency test alone, within a budget."""

from __future__ import annotations

import pytest

from reasoner.conflicts import OutOfTests, minimal_conflict


def clashing(*pairs):
    """A consistency test under which a set is inconsistent when it holds both statements of one of ``pairs``."""
    tests = []

    def consistent(subset):
        tests.append(list(subset))
        return not any(a in subset and b in subset for a, b in pairs)
    return consistent, tests


def test_the_conflict_found_is_the_clashing_pair_among_many():
    consistent, tests = clashing((3, 17))
    assert minimal_conflict(list(range(40)), consistent) == [3, 17]
    assert len(tests) < 20  # far fewer than one test per statement


def test_every_statement_of_the_conflict_is_needed_and_it_is_one_of_the_conflicts():
    consistent, _ = clashing((1, 2), (5, 6))
    found = minimal_conflict(list(range(8)), consistent)
    assert found in ([1, 2], [5, 6])
    assert all(consistent([s for s in found if s != left_out]) for left_out in found)


def test_a_statement_that_clashes_with_the_background_alone_is_found_by_itself():
    assert minimal_conflict(list("abcdef"), lambda subset: "d" not in subset) == ["d"]


def test_consistent_statements_have_no_conflict():
    consistent, tests = clashing()
    assert minimal_conflict(list(range(10)), consistent) is None and len(tests) == 1


def test_known_inconsistent_statements_are_not_tested_whole():
    consistent, tests = clashing((0, 9))
    assert minimal_conflict(list(range(10)), consistent, known_inconsistent=True) == [0, 9]
    assert list(range(10)) not in tests


def test_the_search_gives_up_past_its_budget():
    consistent, tests = clashing((0, 63))
    with pytest.raises(OutOfTests):
        minimal_conflict(list(range(64)), consistent, budget=3)
    assert len(tests) == 3
