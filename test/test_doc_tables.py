"""The plug-ins' parameter tables on their own pages (msg_docs/mavlink.md "Parameters",
msg_docs/log_format.md "Parameters") read cell by cell against what the plug-ins declare:
type, default, range or choices, and read once at start."""

from __future__ import annotations

import re
from pathlib import Path

from catapult_twin.log import settings as log_settings
from catapult_twin.mavlink import settings as mavlink_settings

DOCS = Path(__file__).resolve().parents[1] / "msg_docs"
TYPES = {"bool": bool, "string": str, "int": int, "double": float}


def table(page: str, header: str) -> dict[str, list[str]]:
    """First cell (backticks stripped) -> the row's cells, of the table whose first header is ``header``."""
    rows, inside = {}, False
    for line in (DOCS / page).read_text().splitlines():
        if not line.startswith("|"):
            inside = False
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells[0] == header:
            inside = True
        elif inside and not set(cells[0]) <= set("-: "):
            rows[cells[0].strip("`")] = cells
    return rows


def default_of(cell: str, kind: type):
    text = cell.strip("`")
    if kind is bool:
        return {"true": True, "false": False}[text]
    if kind is str:
        return "" if text in ('""', "") else text
    return kind(text)


def test_the_mavlink_parameter_table_is_what_the_plugin_declares():
    rows = table("mavlink.md", "name")
    specs = {s.name: s for s in mavlink_settings.PARAMETERS}
    assert set(rows) == set(specs)
    for name, (_, type_cell, default_cell, range_cell, _meaning) in rows.items():
        spec, kind = specs[name], TYPES[type_cell]
        assert type(spec.default) is kind, (name, spec.default)
        assert spec.default == default_of(default_cell, kind), (name, default_cell, spec.default)
        m = re.fullmatch(r"([\d.]+)-([\d.]+)( Hz)?", range_cell)
        if m:
            assert (spec.lo, spec.hi) == (kind(m[1]), kind(m[2])), (name, range_cell, spec.lo, spec.hi)
        else:
            assert range_cell in ("", "see below") and spec.lo is None and spec.hi is None, (name, range_cell)
        assert spec.read_only, f"{name}: the page says all are read once at node start"


def test_the_log_parameter_table_is_what_the_plugin_declares():
    rows = table("log_format.md", "parameter")
    specs = {s.name: s for s in log_settings.PARAMETERS}
    assert set(rows) == set(specs)
    for name, (_, type_cell, default_cell, _meaning) in rows.items():
        spec = specs[name]
        kind = TYPES[type_cell.split(",")[0].split(":")[0]]
        assert type(spec.default) is kind, (name, spec.default)
        assert spec.default == default_of(default_cell, kind), (name, default_cell, spec.default)
        if ">= 0" in type_cell:
            assert spec.lo == 0, (name, spec.lo)
        choices = re.findall(r"`(\w+)`", type_cell.partition(":")[2])
        assert tuple(spec.choices or ()) == tuple(choices), (name, choices, spec.choices)
        assert spec.read_only, f"{name}: the page says all four are read once at start"
