"""The paper's Table 2 reproduced from the shipped scenes: the project's copy of the table
(``scenes/table2.csv``), the selection of each column (``scenes/table2_columns.csv``), and the comparison."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from .analysis import analyse
from .knowledge import KnowledgeBase
from .queries import PROJECT_ROOT
from .scene import read_scene

SCENE_DIR = PROJECT_ROOT / "scenes"
SYMBOL = {"permitted": "y", "denied": "-", "needs_knowledge": "n"}


@dataclass(frozen=True)
class Column:
    """One column of Table 2: a scene file and the main, primary and secondary object it selects."""

    name: str
    scene: str
    main: str
    primary: str
    secondary: str


@dataclass(frozen=True)
class Cell:
    """One cell of Table 2: the paper's symbol (y, - or n) and the reproduced one."""

    row: int
    action: str
    column: str
    paper: str
    reproduced: str

    @property
    def agrees(self) -> bool:
        """Whether the reproduced symbol is the paper's."""
        return self.paper == self.reproduced


def _read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


def paper_table(scene_dir: Path = SCENE_DIR) -> tuple[list[Column], list[dict[str, str]]]:
    """The columns of Table 2 and its rows (row, action, one symbol per column) as the project keeps them."""
    columns = [Column(r["column"], r["scene"], r["main"], r["primary"], r["secondary"])
               for r in _read_csv(scene_dir / "table2_columns.csv")]
    return columns, _read_csv(scene_dir / "table2.csv")


def reproduce_table2(kb: KnowledgeBase, scene_dir: Path = SCENE_DIR) -> list[Cell]:
    """Every cell of Table 2, the paper's symbol beside the one the reasoner computes from the shipped scenes."""
    columns, rows = paper_table(scene_dir)
    cells = []
    for column in columns:
        scene = read_scene(scene_dir / column.scene)
        analysis = analyse(kb, scene, column.main, column.primary, column.secondary)
        for row in rows:
            try:
                reproduced = SYMBOL[analysis.verdict(row["action"])]
            except KeyError:
                reproduced = "?"  # the ontology has no such action
            cells.append(Cell(int(row["row"]), row["action"], column.name, row[column.name], reproduced))
    return cells
