"""JUnit XML of scenario runs, as CI systems read it (GitLab, Jenkins, GitHub test reporters).

One ``<testsuite name="catapult-twin scenarios">`` with one ``<testcase>`` per scenario
(``classname`` = the file's folder, ``name`` = the scenario's name, ``file``, ``time`` in s); a
failed expectation is a ``<failure>``, a twin that did not start or crashed an ``<error>``
(``message`` = the one-line reason, the text = the step log and the twin's stderr tail).
"""

from __future__ import annotations

import datetime as _dt
import socket
import xml.etree.ElementTree as ET
from pathlib import Path

from .scenario import ScenarioOutcome

SUITE_NAME = "catapult-twin scenarios"


def junit_xml(outcomes: list[ScenarioOutcome]) -> str:
    """The JUnit XML document (text) of ``outcomes``."""
    failures = sum(o.status == "failed" for o in outcomes)
    errors = sum(o.status == "error" for o in outcomes)
    total = f"{sum(o.duration for o in outcomes):.3f}"
    root = ET.Element("testsuites", tests=str(len(outcomes)), failures=str(failures), errors=str(errors), time=total)
    suite = ET.SubElement(
        root, "testsuite", name=SUITE_NAME, tests=str(len(outcomes)), failures=str(failures), errors=str(errors),
        skipped="0", time=total, timestamp=_dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%S"),
        hostname=socket.gethostname(),
    )  # fmt: skip
    for o in outcomes:
        path = Path(o.scenario.path)
        case = ET.SubElement(
            suite,
            "testcase",
            classname=path.parent.name or "scenarios",
            name=o.scenario.name,
            file=str(path),
            time=f"{o.duration:.3f}",
        )
        if o.status != "passed":
            kind = "failure" if o.status == "failed" else "error"
            element = ET.SubElement(case, kind, message=o.message, type="ExpectationFailed" if kind == "failure" else "TwinError")
            element.text = "\n".join([*o.log, o.detail]).strip()
        if o.log:
            ET.SubElement(case, "system-out").text = "\n".join(o.log)
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_junit(outcomes: list[ScenarioOutcome], path: str | Path) -> Path:
    """Write ``junit_xml(outcomes)`` to ``path`` (folders created); the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(junit_xml(outcomes), encoding="utf-8")
    return path
