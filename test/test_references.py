"""The repository cites only what is in it: no reference to the old reference page or to tracker items.

The model's reference is ``docs/model.md`` (cited as ``docs/model.md §N`` or ``eq. N.k``) and the
paper (``Khrulev 2023 eq. N``). A citation of the old page by section (the word "spec" followed
by a section sign), of a tracker number (the word "issue" followed by a number) or of the
``shared/`` folder outside the repository points a reader at something they cannot open: this
test fails on any, in every text file of the repository. And every citation of docs/model.md
names a section or an equation the page has.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

#: What must not appear (case-insensitive): a section of the old page, a tracker number, the
#: folder outside the repository that held the page and the paper.
FORBIDDEN = {
    "a section of the old reference page (cite docs/model.md §N)": re.compile(r"\bspec(?:'s)?\s*§", re.IGNORECASE),
    "a tracker number (say what it carried)": re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE),
    "a path outside the repository": re.compile(r"shared/(?:spec|paper)\b"),
}

#: Folders that are not the project's text: tool state, build output, generated data.
SKIP_DIRS = {".git", ".venv", "venv", "build", "install", "log", "out", "__pycache__", ".pytest_cache", ".ruff_cache"}



def _text_files() -> list[Path]:
    files = []
    for path in sorted(REPO.rglob("*")):
        rel = path.relative_to(REPO)
        if not path.is_file() or any(part in SKIP_DIRS or part.endswith(".egg-info") for part in rel.parts):
            continue
        try:
            path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary (figures, logs)
        files.append(path)
    return files


FILES = _text_files()


def _hits(path: Path) -> list[str]:
    found = []
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        for what, pattern in FORBIDDEN.items():
            m = pattern.search(line)
            if m:
                found.append(f"{path.relative_to(REPO)}:{number}: {what}: {m.group(0)!r} in {line.strip()[:100]!r}")
    return found


def test_the_scan_sees_the_repository():
    names = {str(p.relative_to(REPO)) for p in FILES}
    assert {"README.md", "docs/model.md", "catapult_twin/model/dynamics.py", "test/independent.py"} <= names
    assert not any(n.endswith(".png") for n in names)


# The citations are spelled with an escaped space or split literals, so this file does not cite itself.
@pytest.mark.parametrize("text, caught", [
    ("see spec\u0020§6 for the forces", True),
    ("the spec's\u0020§12 fields", True),
    ("Spec\u0020§3", True),
    ("(issue\u002014 item 22)", True),
    ("Issue\u00207: hardening", True),
    ("issue\u0020#9", True),
    ("in `shared/" "spec/model.md`", True),
    ("docs/model.md §6, eq. 6.4", False),
    ("Khrulev 2023 eq. 22", False),
    ("the MAVLink 2 signing spec", False),
    ("def spec(default, unit)", False),
    ("a known issue with DDS", False),
])
def test_the_patterns_catch_citations_and_nothing_else(text, caught):
    assert any(p.search(text) for p in FORBIDDEN.values()) == caught, text


def test_no_reference_to_what_is_not_in_the_repository():
    hits = [h for path in FILES for h in _hits(path)]
    assert not hits, "cite docs/model.md or the paper, or say what the reference carried:\n" + "\n".join(hits)



#: A citation of docs/model.md: its sections (``§9``, ``§3-§5``) or equations (``eq. 6.4``, ``eqs. 7.1-7.11``).
CITATION = re.compile(r"docs/model\.md(?:'s)?\s+(§\s*\d+(?:\s*(?:-|–|,|and)\s*§?\d+)*|eqs?\.\s*\d+\.\d+(?:\s*(?:-|–|,|and)\s*\d+\.\d+)*)")
#: Inside docs/model.md and test/independent.py (written from it) a bare ``eq. N.k`` is one of its equations.
BARE_EQUATION = re.compile(r"\beqs?\.\s*(\d+\.\d+(?:\s*(?:-|–|,|and)\s*\d+\.\d+)*)")


def _model_page() -> tuple[set[int], set[str]]:
    text = (REPO / "docs" / "model.md").read_text()
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", text, re.M)}
    equations = set(re.findall(r"\((\d+\.\d+)\)\s*$", text, re.M))
    return sections, equations


def _cited(fragment: str) -> tuple[set[int], set[str]]:
    if "§" in fragment:
        return {int(n) for n in re.findall(r"\d+", fragment)}, set()
    return set(), set(re.findall(r"\d+\.\d+", fragment))


def test_model_page_numbers_its_sections_and_equations():
    sections, equations = _model_page()
    assert sections == set(range(1, max(sections) + 1)), f"docs/model.md sections are not numbered 1..N: {sorted(sections)}"
    assert len(equations) >= 50 and {"3.2", "4.4", "5.6", "7.8", "8.2", "9.2", "10.3"} <= equations


def test_every_citation_of_the_model_page_exists():
    """``docs/model.md §N`` / ``eq. N.k`` anywhere, and bare ``eq. N.k`` in the page and in
    test/independent.py, name a section or an equation label the page has (a renumbering that
    leaves a citation behind fails here)."""
    sections, equations = _model_page()
    bad = []
    for path in FILES:
        rel = str(path.relative_to(REPO))
        text = path.read_text(encoding="utf-8")
        fragments = [m.group(1) for m in CITATION.finditer(text)]
        if rel in ("docs/model.md", "test/independent.py"):
            fragments += ["eq. " + m.group(1) for m in BARE_EQUATION.finditer(text)]
        for fragment in fragments:
            secs, eqs = _cited(fragment)
            if not secs <= sections or not eqs <= equations:
                bad.append(f"{rel}: {fragment!r}")
    assert not bad, "citations of docs/model.md that name no section or equation there:\n" + "\n".join(bad)
