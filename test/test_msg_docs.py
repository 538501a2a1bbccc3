"""msg_docs/ stays true to the code: every parameter, topic, service and state is documented."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
from node_process import NodeProcess, RosClient
from rclpy._rclpy_pybind11 import NodeNameNonExistentError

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
    with NodeProcess(ros_domain, ["-p", "time_scale:=2.0", "-p", "log.enabled:=false", "-p", "mavlink.enabled:=false"]), RosClient(ros_domain) as ros:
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


# --- every behaviour row is named by a test -------------------------------------------------
#: The pages whose tables state behaviour (a table row no test names is a promise nobody checks), and for each the header of each table
#: whose rows must each be named in a test's ``# msg_docs/<page>: <row>, <row>`` comment; a
#: table checked row by row by one test that parses it needs that test to say "every row of
#: the <first header cell> table" instead.
ROW_TABLES = {
    "topics.md": {"topic": "rows"},
    "services.md": {"service": "rows"},
    "state_machine.md": {"state": "rows", "state \\ command": "every row"},
    "faults.md": {"parameter": "rows"},
    "parameters.md": {"name": "every row"},
}


def table_rows(text: str) -> dict[str, list[str]]:
    """First header cell -> the first cell of each row, of every Markdown table on a page."""
    tables, header = {}, None
    for line in text.splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        if header is None:
            header = cells[0]
            tables.setdefault(header, [])
        elif not set(cells[0]) <= set("-: "):
            tables[header].append(cells[0])
    return tables


def row_key(cell: str) -> str:
    """The name a test comment uses for a row: the first `backticked` name, else the cell."""
    m = re.search(r"`([^`]+)`", cell)
    return m[1] if m else cell


def marker_texts() -> dict[str, str]:
    """Page -> the text of every ``# msg_docs/<page>: ...`` comment in the tests (a comment block
    may name several pages; each page's part runs to the next page named or the block's end)."""
    out: dict[str, str] = {}
    for path in sorted(Path(__file__).parent.glob("*.py")):
        block: list[str] = []
        for line in [*path.read_text().splitlines(), ""]:
            stripped = line.strip()
            if stripped.startswith("#"):
                block.append(stripped.lstrip("# "))
                continue
            parts = re.split(r"msg_docs/(\w+\.md): ", " ".join(block))
            for name, text in zip(parts[1::2], parts[2::2], strict=True):
                out[name] = out.get(name, "") + " " + text
            block = []
    return out


def test_every_behaviour_row_of_the_pages_is_named_by_a_test():
    markers = marker_texts()
    missing = []
    for name, tables in ROW_TABLES.items():
        found = table_rows(page(name))
        said = markers.get(name, "")
        for header, how in tables.items():
            assert header in found, f"{name}: no table headed {header!r}"
            if how == "every row":
                if f"every row of the {header} table" not in said:
                    missing.append(f"{name}: every row of the {header} table")
                continue
            for cell in found[header]:
                key = row_key(cell)
                if not re.search(rf"(?<![\w/~.]){re.escape(key)}(?![\w.])", said):
                    missing.append(f"{name}: {key}")
    assert not missing, "rows no test names (add a '# msg_docs/<page>: <row>' comment to the test that checks it):\n" + "\n".join(missing)
