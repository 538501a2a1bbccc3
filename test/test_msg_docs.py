"""msg_docs/ stays true to the code: every parameter, topic, service and state is documented, and every
row of every table is tied to the tests that assert it (test/doc_rows.py)."""

from __future__ import annotations

import ast
import functools
import importlib.util
import re
from pathlib import Path

import doc_rows
import pytest
from rclpy._rclpy_pybind11 import NodeNameNonExistentError

from catapult_twin.client.process import RawTwinProcess
from catapult_twin.client.ros_probe import RosProbe
from catapult_twin.model import RESULT_FIELDS, config
from catapult_twin.node.ros_interfaces import CLOCK_TOPIC, SERVICES, TOPICS
from catapult_twin.twin.keys import NODE_KEYS
from catapult_twin.twin.state_machine import STATES

DOCS = Path(__file__).resolve().parents[1] / "msg_docs"
#: Parameters every rclpy node has; documented by ROS itself.
STANDARD_PARAMETERS = {"use_sim_time", "start_type_description_service"}


def page(name: str) -> str:
    return (DOCS / name).read_text()


def documented_names(text: str) -> set[str]:
    """Every `backticked` name on a page."""
    return set(re.findall(r"`([^`]+)`", text))


def test_parameters_page_lists_every_key_with_unit_default_range():
    text = page("parameters.md")
    rows = {line.split("|")[1].strip(" `"): line for line in text.splitlines() if line.startswith("| `")}
    for key in config.SCHEMA.values():
        assert key.name in rows, key.name
        assert key.unit in rows[key.name]
    for key in NODE_KEYS:
        assert key.name in rows, key.name
        assert repr(key.default) in rows[key.name]


def test_parameters_page_generated_block_is_current():
    spec = importlib.util.spec_from_file_location("gen", DOCS.parent / "tools" / "gen_parameters_md.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    text = page("parameters.md")
    assert gen.render(text) == text, "msg_docs/parameters.md is stale: run tools/gen_parameters_md.py"


def test_topics_services_states_documented():
    topics, services, states = page("topics.md"), page("services.md"), page("state_machine.md")
    names = documented_names(topics)
    for t in (*TOPICS, CLOCK_TOPIC):
        assert t.name in names, t.name
        assert t.type_name in topics, t.type_name
    for field in RESULT_FIELDS:
        assert f"`{field}`" in topics, field
    for name in SERVICES:
        assert f"`{name}`" in services, name
    for state in STATES:
        assert state in states and state in topics, state


@pytest.mark.ros
def test_live_node_interfaces_all_documented(ros_domain):
    """What the running node really declares and advertises is on the pages."""
    params_text, topics_text, services_text = page("parameters.md"), page("topics.md"), page("services.md")
    with RawTwinProcess(ros_domain, ["-p", "time_scale:=2.0", "-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]), RosProbe(ros_domain) as ros:
        ros.wait_for_service("/catapult/arm", 30.0)
        names = ros.list_parameters("/catapult")
        node = ("catapult", "/")

        def graph():
            try:
                pubs = dict(ros.node.get_publisher_names_and_types_by_node(*node))
                srvs = dict(ros.node.get_service_names_and_types_by_node(*node))
            except NodeNameNonExistentError:  # its services can be discovered before its name
                return None
            return (pubs, srvs) if "/clock" in pubs and "/catapult/clear_fault" in srvs else None

        pubs, srvs = ros.wait_for(graph, 20.0, "the node's publishers and services in the graph")
    for name in names:
        if name not in STANDARD_PARAMETERS:
            assert f"`{name}`" in params_text, f"parameter {name} not in msg_docs/parameters.md"
    for topic, types in pubs.items():
        if topic in ("/rosout", "/parameter_events"):
            continue
        private = topic.replace("/catapult/", "~/")
        assert f"`{private}`" in topics_text or f"`{topic}`" in topics_text, f"topic {topic} not in msg_docs/topics.md"
        assert types[0] in topics_text
    for srv, types in srvs.items():
        private = srv.replace("/catapult/", "~/")
        if types[0].startswith("rcl_interfaces/") or types[0].startswith("type_description_interfaces/"):
            continue  # standard parameter / type description services
        assert f"`{private}`" in services_text, f"service {srv} not in msg_docs/services.md"


# --- every row of every page is tied to the test that asserts it ------------------------------
TESTS = Path(__file__).resolve().parent


def page_tables(text: str) -> list[tuple[str, list[str]]]:
    """(table name, row keys) of every Markdown table on a page, indented ones too.

    A table is named by its first header cell, ``#2`` added for the page's second table of that
    header; a row by the first cell's first `backticked` name when the cell starts with one,
    else by its text without backticks (the second cell's when the first is empty).
    """
    tables: list[tuple[str, list[str]]] = []
    header, fenced = None, False
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("```"):
            fenced = not fenced
        if fenced or not stripped.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", stripped.strip("|"))]
        if header is None:
            header = cells[0]
            seen = sum(1 for name, _ in tables if name.split("#")[0] == header)
            tables.append((header if not seen else f"{header}#{seen + 1}", []))
            continue
        if all(set(c) <= set("-: ") for c in cells):
            continue
        m = re.match(r"`([^`]+)`", cells[0])
        cell = cells[0] or (cells[1] if len(cells) > 1 else "")
        tables[-1][1].append(m[1] if m else re.sub(r"\s+", " ", cell.replace("`", "")))
    return tables


@functools.cache
def _module(path: Path) -> tuple[ast.Module, str]:
    text = path.read_text()
    return ast.parse(text), text


def resolve_test(test_id: str) -> tuple[Path, ast.FunctionDef, ast.Module, str]:
    """The test function ``file.py::name`` (a file split into ``file_*.py``: looked for there)."""
    file_name, _, name = test_id.partition("::")
    path = TESTS / file_name
    candidates = [path] if path.exists() else sorted(TESTS.glob(f"{path.stem}_*.py"))
    for candidate in candidates:
        tree, text = _module(candidate)
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name == name:
                return candidate, node, tree, text
    elsewhere = [p.name for p in sorted(TESTS.glob("test_*.py")) if re.search(rf"^\s*def {re.escape(name)}\(", p.read_text(), re.M)]
    raise AssertionError(f"{test_id}: no such test" + (f" (it is in {', '.join(elsewhere)})" if elsewhere else ""))


def reached(func: ast.FunctionDef, tree: ast.Module, depth: int = 2) -> list[ast.AST]:
    """``func`` and the module-level functions and constants it names, to ``depth`` levels."""
    top = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top[node.name] = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                if isinstance(target, ast.Name):
                    top[target.id] = node
    out, frontier = [func], [func]
    for _ in range(depth):
        names = {n.id for f in frontier for n in ast.walk(f) if isinstance(n, ast.Name)}
        frontier = [top[n] for n in sorted(names) if n in top and top[n] not in out]
        out += frontier
    return out


def judges(nodes: list[ast.AST]) -> bool:
    """An ``assert``, ``pytest.raises`` or ``pytest.fail`` in the test or what it calls."""
    for node in nodes:
        for n in ast.walk(node):
            if isinstance(n, ast.Assert):
                return True
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "pytest" and n.attr in ("raises", "fail"):
                return True
    return False


def needles(page_name: str, key: str) -> tuple[str, ...]:
    """What a test of the row spells, any of: ``NEEDLES``, else the key (a private name as
    ``/name`` or the quoted ``"name"``)."""
    if (page_name, key) in doc_rows.NEEDLES:
        return (doc_rows.NEEDLES[page_name, key],)
    if key.startswith("~/"):
        return key[1:], f'"{key[2:]}"', f"'{key[2:]}'"
    return (key,)


def test_every_row_of_every_page_is_tied_to_a_test():
    missing, stale = [], []
    pages = sorted(p.name for p in DOCS.glob("*.md"))
    assert {"mavlink.md", "log_format.md"} <= set(pages)
    for name in pages:
        tables = page_tables(page(name))
        tied = doc_rows.ROWS.get(name, {})
        for table, keys in tables:
            assert len(keys) == len(set(keys)), f"{name}: table {table!r} has two rows of one key: {keys}"
            if (name, table) in doc_rows.NOT_PROMISES or (name, table) in doc_rows.EVERY_ROW:
                continue
            missing += [f"{name}: {table}: {key}" for key in keys if key not in tied.get(table, {})]
            stale += [f"{name}: {table}: {key}" for key in tied.get(table, {}) if key not in keys]
        stale += [f"{name}: {table}" for table in tied if table not in dict(tables)]
    for (name, table) in [*doc_rows.EVERY_ROW, *doc_rows.NOT_PROMISES]:
        if table not in dict(page_tables(page(name))):
            stale.append(f"{name}: {table}")
    assert not missing, "rows no test is tied to (add them to test/doc_rows.py with the test that asserts each):\n" + "\n".join(missing)
    assert not stale, "test/doc_rows.py names rows the pages no longer have:\n" + "\n".join(stale)


def test_every_tied_test_exists_asserts_and_names_its_row():
    wrong = []
    ties = [(name, key, tests) for name, tables in doc_rows.ROWS.items() for rows in tables.values() for key, tests in rows.items()]
    ties += [(name, name, tests) for (name, _table), tests in doc_rows.EVERY_ROW.items()]  # such a test reads the page
    for name, key, tests in ties:
        assert tests, f"{name}: {key}: no test"
        for test_id in tests:
            try:
                _path, func, tree, text = resolve_test(test_id)
            except AssertionError as exc:
                wrong.append(str(exc))
                continue
            nodes = reached(func, tree)
            if not judges(nodes):
                wrong.append(f"{test_id} ({name}: {key}): asserts nothing")
            spelled = needles(name, key)
            source = "\n".join(ast.get_source_segment(text, n) or "" for n in [*nodes, *func.decorator_list]).lower()
            if not any(s.lower() in source for s in spelled):
                wrong.append(f"{test_id} ({name}: {key}): never names {' or '.join(spelled)}")
    assert not wrong, "\n".join(wrong)


#: The placeholder topics.md writes status names with, and what it stands for here.
FQN_PLACEHOLDER = "<fully qualified node name>"


@pytest.mark.ros
def test_status_names_are_the_documented_fully_qualified_ones(ros_domain):
    """topics.md writes each status name as ``"<fully qualified node name>: <kind>"``; a node in
    a namespace tells that apart from the bare node name ("/pad7/catapult: ..." vs "catapult: ...")."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import String

    documented = {kind: holder for holder, kind in re.findall(r'`name = "(<[^>]+>): ([a-z ]+)"`', page("topics.md"))}
    assert {"transition", "launch report", "predicted launch"} <= set(documented), documented
    assert set(documented.values()) == {FQN_PLACEHOLDER}, documented
    fqn, node_name = "/pad7/catapult", "catapult"
    args = ["-r", "__ns:=/pad7", "-p", "log.enabled:=false", "-p", "mavlink.enabled:=false", "-p", "charge.instant:=true", "-p", "time_scale:=10.0"]
    with RawTwinProcess(ros_domain, args) as twin, RosProbe(ros_domain) as ros:
        logs = {leaf: ros.subscribe_latched(f"{fqn}/{leaf}", DiagnosticArray) for leaf in ("transitions", "predicted_launch", "launch_report")}
        ros.subscribe_latched(f"{fqn}/state", String)
        diagnostics = ros.subscribe("/diagnostics", DiagnosticArray)
        ros.wait_for_service(f"{fqn}/arm", 30.0)
        ros.wait_for_state(f"{fqn}/state", "SAFE", 30.0)
        assert ros.trigger(f"{fqn}/arm").success
        ros.wait_for_state(f"{fqn}/state", "ARMED", 30.0)
        assert ros.trigger(f"{fqn}/release").success
        ros.wait_for_state(f"{fqn}/state", "LAUNCHED", 60.0)
        ros.wait_for(lambda: logs["launch_report"] and diagnostics, 10.0, "the launch report and /diagnostics")
        assert twin.alive(), twin.stderr()
    for leaf, kind in (("transitions", "transition"), ("predicted_launch", "predicted launch"), ("launch_report", "launch report")):
        want = f"{documented[kind].replace(FQN_PLACEHOLDER, fqn)}: {kind}"
        statuses = [st for _, m in logs[leaf] for st in m.status]
        assert statuses and {st.name for st in statuses} == {want}, (leaf, {st.name for st in statuses})
        assert {st.hardware_id for st in statuses} == {node_name}, (leaf, {st.hardware_id for st in statuses})
    names = {st.name for _, m in diagnostics for st in m.status}
    assert f"{fqn}: state" in names and all(n.startswith(f"{fqn}: ") for n in names), names
