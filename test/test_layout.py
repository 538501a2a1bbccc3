"""The package's architecture, read from the source (ast): folders as layers, imports pointing down.

Layers (README "Where each part lives"): ``model`` < ``plugin_api`` < ``twin`` / ``mavlink`` /
``log`` < ``topics`` / ``studies`` < ``node`` / ``standalone`` < ``client`` < ``cli``. A module may
import its own folder and any lower layer, never a higher one or a sibling of its own layer; no
import cycle between modules; ``model`` imports nothing of the package outside itself and only
numpy/scipy outside the standard library; the ROS-free parts never import ROS, the MAVLink-only
twin never rclpy; no module over ~500 lines; every package says in its docstring what lives
there and names each of its modules.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "catapult_twin"
PKG = "catapult_twin"

#: folder -> layer; a module imports only its own folder and lower layers.
LAYERS = {
    "model": 0, "plugin_api": 1, "twin": 2, "mavlink": 2, "log": 2, "topics": 3, "studies": 3,
    "node": 4, "standalone": 4, "client": 5, "cli": 6,
}
#: Top-level distributions that are ROS 2 (rclpy and generated interface packages).
ROS_TOPS = {
    "rclpy", "rcl_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs", "std_srvs", "diagnostic_msgs",
    "rosgraph_msgs", "builtin_interfaces", "visualization_msgs", "nav_msgs", "rosidl_runtime_py", "launch", "launch_ros",
}
#: Modules that must run without ROS (the offline model, the studies, the log reader and its helpers).
ROS_FREE_PREFIXES = ("catapult_twin.model", "catapult_twin.studies", "catapult_twin.log.reader", "catapult_twin.twin")
#: Modules that use ROS message classes but never rclpy (the MAVLink-only twin runs without it).
RCLPY_FREE_PREFIXES = ("catapult_twin.topics", "catapult_twin.standalone", "catapult_twin.client.in_process")
#: The named exception: ``serialize_exact`` falls back to rclpy (imported then) only for the IDL
#: types its packers do not write (wchar, wstring, long double), which no topic of the twin has;
#: test_standalone.py runs the MAVLink-only twin with rclpy unimportable.
RCLPY_FALLBACKS = {"catapult_twin.log.cdr"}
#: Outside the standard library, what the physics core may import (brief: "numpy/scipy only").
MODEL_EXTERNAL = {"numpy", "scipy"}
#: The named exceptions: the presets are YAML, and an installed package finds its share/ folder
#: through the ament index (pure Python, optional: guarded, with sys.prefix as the fallback);
#: the offline kernel's compiled variant is built by numba (docs/model.md §12; the node never imports it).
MODEL_EXCEPTIONS = {
    "catapult_twin.model.config": {"yaml", "ament_index_python"},
    "catapult_twin.model.compiled": {"numba"},
}
MAX_LINES = 500


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE_DIR.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


MODULES = _modules()


def _imports(name: str, path: Path) -> tuple[set[str], set[str]]:
    """(package modules imported, external top-level names imported), lazy imports included."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rsplit(".", 1)[0]
    internal: set[str] = set()
    external: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                (internal if alias.name.split(".")[0] == PKG else external).add(
                    _resolve(alias.name) if alias.name.split(".")[0] == PKG else alias.name.split(".")[0]
                )
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module.split(".")[0] != PKG:
                    external.add(node.module.split(".")[0])
                    continue
                base = node.module
            else:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                internal.add(sub if sub in MODULES else _resolve(base))
    internal.discard(name)
    return internal, external


def _resolve(dotted: str) -> str:
    while dotted not in MODULES and "." in dotted:
        dotted = dotted.rsplit(".", 1)[0]
    return dotted


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _folder(name: str) -> str | None:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_every_module_lives_in_a_known_folder():
    loose = [n for n in MODULES if _folder(n) is None and n not in (PKG, f"{PKG}.__main__")]
    assert not loose, f"modules outside the part folders {sorted(LAYERS)}: {loose}"


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Edges ``a -> b`` of a module graph where b's folder is not below a's (own folder and root aside)."""
    wrong = []
    for name, targets in graph.items():
        mine = _folder(name)
        for target in targets:
            theirs = _folder(target)
            if target == PKG or theirs is None or theirs == mine or mine is None:
                continue  # the root package (version), the entry modules, the own folder
            if LAYERS[theirs] >= LAYERS[mine]:
                wrong.append(f"{name} -> {target}")
    return sorted(wrong)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of a module graph, as a path that returns to its start, or None."""
    # a package's __init__ re-exporting its children is not a cycle: drop child -> own package edges
    edges = {n: {t for t in ts if t in graph and t != PKG and not n.startswith(t + ".")} for n, ts in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for t in sorted(edges[n]):
            if state.get(t) == 1:
                return [*stack[stack.index(t):], t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(edges):
        if n not in state:
            cycle = visit(n)
            if cycle:
                return cycle
    return None


INTERNAL = {n: internal for n, (internal, _) in GRAPH.items()}


def test_imports_point_down_only():
    wrong = upward_imports(INTERNAL)
    assert not wrong, "imports that do not point down (cli > client > node/studies > mavlink/log > plugin_api > model):\n" + "\n".join(wrong)


def test_no_import_cycle():
    cycle = find_cycle(INTERNAL)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_checks_see_what_they_must():
    """The checks themselves, on a made-up graph with one upward import and one cycle."""
    graph = {
        "catapult_twin.model.a": {"catapult_twin.node.x"},  # upward
        "catapult_twin.node.x": {"catapult_twin.log.y"},
        "catapult_twin.log.y": {"catapult_twin.log.z"},
        "catapult_twin.log.z": {"catapult_twin.log.y"},  # cycle y -> z -> y
        "catapult_twin.cli.c": {"catapult_twin.studies.s", "catapult_twin"},
        "catapult_twin.studies.s": set(),
    }
    assert upward_imports(graph) == ["catapult_twin.model.a -> catapult_twin.node.x"]
    assert find_cycle(graph) == ["catapult_twin.log.y", "catapult_twin.log.z", "catapult_twin.log.y"]
    assert find_cycle({k: v for k, v in graph.items() if k != "catapult_twin.log.z"}) is None


def test_model_imports_only_itself_numpy_and_scipy():
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    for name, (internal, external) in GRAPH.items():
        if _folder(name) != "model":
            continue
        outside = sorted(t for t in internal if _folder(t) != "model")
        assert not outside, f"{name} imports {outside} from outside model/"
        allowed = MODEL_EXTERNAL | MODEL_EXCEPTIONS.get(name, set())
        foreign = sorted(e for e in external if e not in stdlib and e not in allowed)
        assert not foreign, f"{name} imports {foreign}: the physics core may use numpy and scipy only"


def _closure(name: str) -> set[str]:
    seen: set[str] = set()
    todo = [name]
    while todo:
        n = todo.pop()
        if n in seen or n not in GRAPH:
            continue
        seen.add(n)
        todo.extend(GRAPH[n][0])
    return seen


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith(ROS_FREE_PREFIXES)))
def test_ros_free_parts_never_import_ros(name):
    for module in _closure(name):
        ros = GRAPH[module][1] & ROS_TOPS
        assert not ros, f"{name} reaches {module}, which imports {sorted(ros)}: it must run without ROS"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith(RCLPY_FREE_PREFIXES)))
def test_the_ros_free_adapters_never_import_rclpy(name):
    # the MAVLink-only twin and the in-process twin use message classes, never the middleware
    for module in _closure(name):
        if module in RCLPY_FALLBACKS:
            continue
        assert "rclpy" not in GRAPH[module][1], f"{name} reaches {module}, which imports rclpy: it must run without it"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_size(name):
    lines = len(MODULES[name].read_text().splitlines())
    assert lines <= MAX_LINES, f"{name} has {lines} lines (at most ~{MAX_LINES}): split it by concern"


@pytest.mark.parametrize("name", sorted(n for n, p in MODULES.items() if p.name == "__init__.py" and n != PKG))
def test_every_package_says_what_lives_there(name):
    doc = ast.get_docstring(ast.parse(MODULES[name].read_text())) or ""
    assert len(doc.split()) >= 12, f"{name}/__init__.py: its docstring must say what lives there and what it may import"
    assert "import" in doc.lower(), f"{name}/__init__.py: its docstring must say what the package may import"


@pytest.mark.parametrize("name", sorted(n for n, p in MODULES.items() if p.name == "__init__.py" and n != PKG))
def test_every_package_lists_its_modules(name):
    """The package's docstring is its file table (the README points there): every module named."""
    doc = ast.get_docstring(ast.parse(MODULES[name].read_text())) or ""
    modules = sorted(p.stem for p in MODULES[name].parent.glob("*.py") if p.name != "__init__.py")
    missing = [m for m in modules if f"``{m}``" not in doc]
    assert not missing, f"{name}/__init__.py: its docstring names no ``{'``, ``'.join(missing)}``"
