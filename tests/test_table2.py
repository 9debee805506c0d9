"""The paper's Table 2, cell by cell, reproduced from the three shipped scenes (145 test cases)."""

import pytest

from reasoner.analysis import analyse
from reasoner.table2 import SYMBOL, paper_table

COLUMNS, ROWS = paper_table()
CASES = [(column, row["action"], row[column.name]) for column in COLUMNS for row in ROWS]


def test_the_table_has_145_cells():
    assert len(CASES) == 145


@pytest.mark.parametrize("column, action, expected", CASES,
                         ids=[f"{column.name}-{action}" for column, action, _ in CASES])
def test_cell(kb, paper_scenes, column, action, expected):
    scene = paper_scenes[column.scene]
    analysis = analyse(kb, scene, column.main, column.primary, column.secondary)
    assert SYMBOL[analysis.verdict(action)] == expected
