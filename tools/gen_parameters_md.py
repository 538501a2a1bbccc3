"""Regenerate the tables of msg_docs/parameters.md from config.SCHEMA and ros_params.NODE_KEYS.

Run from the repo root: ``.venv/bin/python tools/gen_parameters_md.py``; test/test_msg_docs.py
checks that the page holds exactly what this would write.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from catapult_twin.twin.keys import markdown_tables

BEGIN = "<!-- BEGIN GENERATED: tools/gen_parameters_md.py -->"
END = "<!-- END GENERATED -->"
PAGE = Path(__file__).resolve().parents[1] / "msg_docs" / "parameters.md"


def render(text: str) -> str:
    """The page with its generated block replaced by the current tables."""
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    return f"{head}{BEGIN}\n{markdown_tables()}{END}{tail}"


if __name__ == "__main__":
    PAGE.write_text(render(PAGE.read_text()))
    print(f"wrote {PAGE}")
