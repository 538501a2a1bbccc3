"""``python -m catapult_twin.model.build_cache``: compile the offline kernel into numba's on-disk cache.

``make venv`` runs it once (~15-30 s), so the first offline run of a user is not the one that
pays for the compilation. Without numba (or with ``CATAPULT_TWIN_NO_JIT`` set) it says so.
"""

from __future__ import annotations

from . import compiled, offline


def main() -> int:
    """Build (or load) the cache; print where it is and how long it took."""
    if compiled.available():
        print(f"catapult_twin: compiled offline kernel ready in {offline.warm():.1f} s ({compiled.cache_dir()})")
    else:
        print("catapult_twin: numba not available (or CATAPULT_TWIN_NO_JIT set): offline runs interpreted")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
