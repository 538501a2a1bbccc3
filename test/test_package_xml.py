"""package.xml is a manifest ROS tools can read: well-formed XML, REP 149 format 3, and
dependencies rosdep can resolve.

A manifest an XML parser rejects still lets ``colcon build`` exit 0: colcon then takes the
package for a plain Python one, installs no ament hooks, and ``ros2 run catapult_twin sim``
answers "Package 'catapult_twin' not found". So the file is parsed here with a real XML parser
(and with catkin_pkg, which colcon-ros uses), element by element against the format-3
schema, not searched with regular expressions.
"""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MANIFEST = REPO / "package.xml"

#: The children of <package> in the order of the format-3 schema's sequence
#: (ros-infrastructure/rep xsd/package_format3.xsd): rank of each tag.
SCHEMA_ORDER = {
    "name": 0,
    "version": 1,
    "description": 2,
    "maintainer": 3,
    "license": 4,
    "url": 5,
    "author": 6,
    **dict.fromkeys(
        (
            "build_depend",
            "build_export_depend",
            "buildtool_depend",
            "buildtool_export_depend",
            "exec_depend",
            "depend",
            "doc_depend",
            "test_depend",
            "conflict",
            "replace",
        ),
        7,
    ),
    "group_depend": 8,
    "member_of_group": 9,
    "export": 10,
}
#: (tag, least, most) occurrences the schema requires.
REQUIRED = (("name", 1, 1), ("version", 1, 1), ("description", 1, 1), ("maintainer", 1, None), ("license", 1, None), ("export", 0, 1))
#: The schema's patterns: the name (package_format3.xsd) and VersionType (package_common.xsd).
NAME_PATTERN = r"[a-z](_?[a-z0-9]+)*"
VERSION_PATTERN = r"\d+\.\d+\.\d+"
#: PersonWithEmailType's email pattern (package_common.xsd).
EMAIL_PATTERN = r"[-a-zA-Z0-9_%+]+(\.[-a-zA-Z0-9_%+]+)*@[-a-zA-Z0-9%]+(\.[-a-zA-Z0-9%]+)*\.[a-zA-Z]{2,}"

#: rosdep keys this package may use: key -> the PyPI distribution it stands for. Each key is
#: in ros/rosdistro rosdep/python.yaml (checked against its snapshot of 2026-08-22): on
#: Debian/Ubuntu the python3-* ones install the distribution's python3-* package, the
#: *-pip ones and mcap-ros2-support install from pip.
ROSDEP_KEYS = {
    "python3-numpy": "numpy",
    "python3-scipy": "scipy",
    "python3-numba": "numba",
    "python3-yaml": "PyYAML",
    "python3-matplotlib": "matplotlib",
    "python3-tqdm": "tqdm",
    "python3-pymavlink-pip": "pymavlink",
    "mcap-ros2-support": "mcap-ros2-support",
    "python3-pytest": "pytest",
}
#: ROS 2 Jazzy packages (ros/rosdistro jazzy/distribution.yaml) this package may depend on.
ROS_PACKAGES = {
    "rclpy",
    "rcl_interfaces",
    "rosidl_parser",
    "std_msgs",
    "sensor_msgs",
    "geometry_msgs",
    "std_srvs",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "visualization_msgs",
    "nav_msgs",
    "builtin_interfaces",
    "ament_index_python",
    "launch",
    "launch_ros",
}
#: Python module -> the distribution (PyPI name) it comes from, where the two differ.
MODULE_DISTRIBUTION = {"yaml": "PyYAML", "mcap_ros2": "mcap-ros2-support"}


@pytest.fixture(scope="module")
def root() -> ET.Element:
    # ElementTree's expat parser rejects what colcon's rejects (e.g. "--" inside a comment)
    return ET.parse(MANIFEST).getroot()


def _comments() -> str:
    """The text of every XML comment of the manifest (a parser that keeps comments)."""
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    tree = ET.fromstring(MANIFEST.read_text(), parser=parser)
    return " ".join(el.text or "" for el in tree.iter() if el.tag is ET.Comment)


def test_the_manifest_is_well_formed_xml_that_rejects_a_double_hyphen_in_a_comment(tmp_path):
    ET.parse(MANIFEST)  # raises ParseError when not well-formed
    # the parser used here is strict about the very fault that broke the manifest once
    bad = tmp_path / "package.xml"
    bad.write_text(MANIFEST.read_text().replace("<package format", "<!-- the studies' --dask option -->\n<package format", 1))
    with pytest.raises(ET.ParseError, match="not well-formed"):
        ET.parse(bad)


def test_the_manifest_follows_the_format_3_schema(root):
    assert root.tag == "package" and root.get("format") == "3", (root.tag, root.attrib)
    assert "package_format3.xsd" in MANIFEST.read_text().split("<package", 1)[0], "no xml-model reference to the format-3 schema"
    tags = [child.tag for child in root if isinstance(child.tag, str)]
    unknown = [t for t in tags if t not in SCHEMA_ORDER]
    assert not unknown, f"elements the format-3 schema does not have: {unknown}"
    ranks = [SCHEMA_ORDER[t] for t in tags]
    assert ranks == sorted(ranks), f"elements out of the schema's order: {tags}"
    for tag, least, most in REQUIRED:
        n = tags.count(tag)
        assert n >= least and (most is None or n <= most), f"<{tag}> {n} times: the schema allows {least}..{most or 'unbounded'}"
    assert re.fullmatch(NAME_PATTERN, root.findtext("name")) and root.findtext("name") == "catapult_twin"
    assert re.fullmatch(VERSION_PATTERN, root.findtext("version")), root.findtext("version")
    assert root.findtext("description").strip()
    for maintainer in root.findall("maintainer"):
        assert maintainer.text.strip() and re.fullmatch(EMAIL_PATTERN, maintainer.get("email", "")), ET.tostring(maintainer)
    assert all(lic.text.strip() for lic in root.findall("license"))
    assert root.findtext("export/build_type") == "ament_python", "colcon builds it as ament_python only when export/build_type says so"


def test_the_version_is_the_one_setup_py_installs(root):
    calls = [n for n in ast.walk(ast.parse((REPO / "setup.py").read_text())) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup"]
    (version,) = [kw.value.value for kw in calls[0].keywords if kw.arg == "version"]
    assert root.findtext("version") == version


def test_catkin_pkg_reads_it_as_colcon_ros_does(root):
    """colcon-ros identifies a ROS package through catkin_pkg's parser, with its checks."""
    from catkin_pkg.package import parse_package_string

    pkg = parse_package_string(MANIFEST.read_text())
    pkg.validate()
    assert (pkg.name, pkg.package_format) == ("catapult_twin", 3)
    assert [e.content for e in pkg.exports if e.tagname == "build_type"] == ["ament_python"]
    assert {d.name for d in pkg.exec_depends} == {e.text for e in root.findall("exec_depend")}


def test_every_dependency_is_a_rosdep_key_or_a_ros_package(root):
    deps = [el.text for el in root if el.tag.endswith("depend")]
    assert len(deps) == len(set(deps)), f"declared twice: {sorted({d for d in deps if deps.count(d) > 1})}"
    unknown = [d for d in deps if d not in ROSDEP_KEYS and d not in ROS_PACKAGES]
    assert not unknown, f"neither a rosdep key nor a ROS package (rosdep install fails on these): {unknown}"


def _third_party_imports() -> set[str]:
    """Top-level modules the package's code (and its launch file) imports that are not the standard library's."""
    found = set()
    for path in [*(REPO / "catapult_twin").rglob("*.py"), *(REPO / "launch").glob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - {"catapult_twin", "__future__"}


def test_every_module_the_code_imports_is_declared_or_named_in_the_comment(root):
    """An import with no declaration: a Jazzy install by rosdep would lack it. Covered are a
    declared ROS package, the distribution of a declared rosdep key or one it requires (pip
    installs those with it), or a distribution the manifest's comment names (no key)."""
    from importlib.metadata import requires

    declared = {el.text for el in root if el.tag.endswith("depend")}
    covered = {ROSDEP_KEYS[d].lower() for d in declared if d in ROSDEP_KEYS}
    for dist in list(covered):
        covered |= {re.split(r"[ ;<>=!\[]", r, maxsplit=1)[0].lower() for r in requires(dist) or [] if "extra ==" not in r}
    comment = _comments().lower()
    missing = []
    for module in sorted(_third_party_imports()):
        dist = MODULE_DISTRIBUTION.get(module, module).lower()
        if module in declared or dist in covered or re.search(rf"(?<![\w-]){re.escape(dist)}(?![\w-])", comment):
            continue
        missing.append(module)
    assert not missing, f"imported but neither declared in package.xml nor named in its comment: {missing}"
