"""The README is a door that opens: its commands run (or name what exists), its links lead somewhere.

Read from README.md itself, so an edit there is checked without an edit here:

- every ``catapult-twin`` command that runs offline in a second or two (``simulate``, ``design``)
  runs as shown, in this process, and exits 0 (``--json`` prints strict JSON); for the others
  (they need a running twin, a launch log or half a minute) the subcommand exists and every
  ``--option`` shown is in its ``--help``;
- every ``make`` target shown is in the Makefile;
- every ``ros2`` call names a topic or service of msg_docs/ with its type, and ``ros2 launch``
  a launch file and its declared arguments;
- the Python example compiles and calls only ``TwinClient`` methods that exist;
- every relative link and every repository path in backticks exists, and the folder table
  names every package folder;
- it stays near 150 lines.
"""

from __future__ import annotations

import ast
import json
import re
import shlex
from pathlib import Path

import pytest

from catapult_twin.cli import app

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
TEXT = README.read_text()
#: The README's length goal is about 150 lines; this leaves room for a few.
MAX_LINES = 170
#: Subcommands run here as the README shows them: offline, a second or two, no files written.
RUN_HERE = {"simulate", "design"}
#: Top-level entries of the repository a backticked path may start with.
TOP = ("catapult_twin/", "config/", "scenarios/", "launch/", "msg_docs/", "docs/", "test/", "bench/", "tools/")


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", TEXT, re.S | re.M)


def _commands() -> list[list[str]]:
    """Every command line of the bash blocks, split as a shell would, comments dropped."""
    lines = []
    for block in _blocks("bash"):
        for line in block.splitlines():
            words = shlex.split(line, comments=True)
            for part in " ".join(shlex.quote(w) for w in words).split(" && "):
                if part.strip():
                    lines.append(shlex.split(part))
    return lines


COMMANDS = _commands()
TWIN_CLI = [c for c in COMMANDS if c[0].endswith("catapult-twin")]


def test_the_readme_shows_what_these_tests_read():
    assert len(TWIN_CLI) >= 6 and any(c[0] == "make" for c in COMMANDS) and any(c[0] == "ros2" for c in COMMANDS)
    assert len(_blocks("python")) == 1


def test_near_150_lines():
    assert len(TEXT.splitlines()) <= MAX_LINES, f"README.md has {len(TEXT.splitlines())} lines: a door, not a notebook"


@pytest.mark.parametrize("argv", [c[1:] for c in TWIN_CLI if c[1] in RUN_HERE], ids=" ".join)
def test_offline_command_runs_as_shown(argv, capsys, monkeypatch):
    monkeypatch.chdir(REPO)  # the README's paths are relative to a clone's top
    assert app.main(list(argv)) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    if "--json" in argv:
        json.loads(out)  # strict JSON
    else:
        assert "m/s" in out, out


@pytest.mark.parametrize("argv", [c[1:] for c in TWIN_CLI if c[1] not in RUN_HERE], ids=" ".join)
def test_other_command_and_its_options_exist(argv, capsys):
    sub = argv[0]
    assert sub in app.SUBCOMMANDS, f"catapult-twin has no subcommand {sub!r}"
    mode = ["--no-ros"] if "--no-ros" in argv else []  # the MAVLink-only twin has its own arguments
    with pytest.raises(SystemExit) as exc:
        app.main([sub, *mode, "--help"])
    assert exc.value.code == 0
    usage = capsys.readouterr().out
    for option in (a for a in argv[1:] if a.startswith("--")):
        assert option in usage, f"catapult-twin {sub} has no option {option} (its --help:\n{usage})"
    for path in (a for a in argv[1:] if a.startswith(TOP) and "*" not in a):
        assert (REPO / path).exists(), path


def test_make_targets_exist():
    makefile = (REPO / "Makefile").read_text()
    targets = set(re.findall(r"^([A-Za-z][\w-]*):", makefile, re.M))
    shown = {c[1] for c in COMMANDS if c[0] == "make" and len(c) > 1}
    assert shown, "the README shows no make target"
    missing = shown - targets
    assert not missing, f"make targets the README shows but the Makefile lacks: {sorted(missing)}"


def _documented(page: str) -> set[str]:
    """The ``~/name`` (and ``/name``) entries of the first column of a msg_docs page's tables."""
    text = (REPO / "msg_docs" / page).read_text()
    return set(re.findall(r"^\| `(?:~)?(/[\w/]+)`", text, re.M))


def test_ros2_calls_name_documented_interfaces():
    topics, services = _documented("topics.md"), _documented("services.md")
    calls = [c for c in COMMANDS if c[0] == "ros2"]
    assert calls
    for c in calls:
        verb = c[1:3]
        names = [a for a in c if a.startswith("/catapult/")]
        if verb == ["topic", "echo"]:
            assert names and names[0].removeprefix("/catapult") in topics, c
        elif verb == ["service", "call"]:
            assert names and names[0].removeprefix("/catapult") in services, c
            assert c[-1] == "std_srvs/srv/Trigger", c  # msg_docs/services.md: all Trigger
        elif c[1] == "launch":
            launch = (REPO / "launch" / c[3]).read_text()
            for arg in (a.split(":=")[0] for a in c[4:] if ":=" in a):
                assert f'DeclareLaunchArgument("{arg}"' in launch, (c, arg)
        else:
            pytest.fail(f"a ros2 call this test does not know how to check: {c}")


def test_python_example_calls_only_what_twin_client_has():
    (code,) = _blocks("python")
    tree = ast.parse(code)  # compiles
    from catapult_twin.client.twin_client import TwinClient  # its own methods and those it inherits

    members = {name for name in dir(TwinClient) if callable(getattr(TwinClient, name))}
    used = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "twin"}
    assert used and used <= members, f"TwinClient has no {sorted(used - members)}"
    assert "from catapult_twin.client import TwinClient" in code
    from catapult_twin import client

    assert "TwinClient" in client.__all__  # the lazy import the example's first line relies on


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_links_lead_somewhere():
    links = re.findall(r"\]\(([^)\s]+)\)", TEXT)
    assert links
    for link in links:
        if link.startswith(("http://", "https://")):
            continue
        path, _, anchor = link.partition("#")
        target = REPO / path if path else README
        assert target.exists(), f"README links to {link}, which does not exist"
        if anchor:
            headings = re.findall(r"^#+ (.+)$", target.read_text(), re.M)
            assert anchor in {_slug(h) for h in headings}, f"{link}: no heading with that anchor"


def test_paths_in_backticks_exist():
    paths = {p.rstrip(".,:;") for p in re.findall(r"`([^`\s]+)`", TEXT) if p.startswith(TOP) and "<" not in p}
    paths |= {p for p in re.findall(r"`([\w.]+\.(?:txt|cfg|xml|toml))`", TEXT)}
    assert len(paths) >= 5
    missing = sorted(p for p in paths if not (REPO / p).exists())
    assert not missing, f"the README names paths that do not exist: {missing}"


def test_folder_table_names_every_package_folder():
    table = set(re.findall(r"^\| `(\w+)/` \|", TEXT, re.M))
    packages = {p.parent.name for p in (REPO / "catapult_twin").glob("*/__init__.py")}
    assert table == packages, f"folder table {sorted(table)} against the package's folders {sorted(packages)}"
