"""Published data the workbench is checked against, shipped with the package.

- ``pathfinder_tables.csv``: Tables 1-4 of Salama, Davis, Kuo, Rivellini and
  Sabahi, "Simulation of Airbag Impact Dynamics for Mars Landing" (JPL), the
  test and analysis columns, with the corrections of the scanned text in its
  header and ``note`` column.
"""

from __future__ import annotations

import csv
import io
from importlib import resources
from pathlib import Path

from ..errors import InputError

#: The packaged Pathfinder Tables 1-4.
PATHFINDER_TABLES = resources.files(__name__) / "pathfinder_tables.csv"


def read_commented_csv(path: Path | str | None = None) -> list[dict[str, str]]:
    """Rows of a CSV whose leading ``#`` lines are provenance comments (default: the Pathfinder tables)."""
    src = PATHFINDER_TABLES if path is None else Path(path)
    try:
        text = src.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the tables file ({exc})", source=str(src), expected="a UTF-8 CSV file") from None
    body = "\n".join(line for line in text.splitlines() if not line.startswith("#"))
    return list(csv.DictReader(io.StringIO(body)))
