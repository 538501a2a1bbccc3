"""``reproduce(out)``: the paper's Figures 6-12 as PNG and its claims table, written to a folder.

The data comes from ``studies.paper`` (no plotting there), the drawing from ``studies.figures``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .figures import write_figures
from .paper import Claim, Study, claims, claims_markdown, study


@dataclass(frozen=True)
class Reproduction:
    """What ``reproduce`` wrote."""

    figures: list[Path]
    claims_path: Path
    claims: list[Claim]
    study: Study


def reproduce(out_dir: str | Path, progress: Callable[[str], None] | None = None, dpi: int = 100) -> Reproduction:
    """Compute the study and write Figures 6-12 as PNG and ``claims.md`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    st = study(progress)
    if progress:
        progress("writing figures")
    figures = write_figures(st, out, dpi=dpi)
    items = claims(st)
    path = out / "claims.md"
    path.write_text(claims_markdown(items))
    return Reproduction(figures, path, items, st)
