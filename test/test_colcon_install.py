"""What a ROS user gets from ``colcon build`` and ``source install/setup.bash`` (colcon from PyPI).

A clean checkout goes into a temp workspace's src/. colcon must identify it as a ROS
``ament_python`` package (``colcon list``, colcon-package-information): a package it takes
for plain Python builds too, with exit 0, but its install gets none of the ament hooks, so
``setup.bash`` puts nothing on ``AMENT_PREFIX_PATH`` and ``ros2 run catapult_twin sim``
answers "Package 'catapult_twin' not found". So the package is then looked up the way
``ros2 run`` does, in a fresh bash that sourced only the workspace's ``install/setup.bash``,
with no ``AMENT_PREFIX_PATH`` (nor ``PYTHONPATH``) from this test: the ament index gives
the prefix, its ``lib/catapult_twin`` holds the ``sim`` and ``replay`` executables, and
they run from the install space.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: What the package consists of, when the checkout is no git work tree (else: what git tracks).
SOURCES = ("catapult_twin", "config", "launch", "msg_docs", "scenarios", "resource", "package.xml", "setup.py", "setup.cfg", "README.md")
#: The executables ``ros2 run catapult_twin ...`` finds (setup.cfg: scripts in lib/catapult_twin).
EXECUTABLES = ("sim", "replay")
#: Environment a ROS user's shell may carry from elsewhere; the test's shells start without it.
FOREIGN = ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH", "CMAKE_PREFIX_PATH")

#: Run in ``bash`` after ``source install/setup.bash``: the package as ros2cli's ros2pkg finds
#: it (ament_index_python.get_package_prefix, then the executable files in lib/<package>).
PROBE = """
import json, os
from ament_index_python.packages import get_package_prefix, get_package_share_directory
prefix = get_package_prefix("catapult_twin")
lib = os.path.join(prefix, "lib", "catapult_twin")
import catapult_twin
print(json.dumps({
    "ament_prefix_path": os.environ.get("AMENT_PREFIX_PATH"),
    "prefix": prefix,
    "share": get_package_share_directory("catapult_twin"),
    "executables": sorted(n for n in os.listdir(lib) if os.access(os.path.join(lib, n), os.X_OK)),
    "module": catapult_twin.__file__,
}))
"""
#: The package prefix alone, from the ament index (as ``ros2 pkg prefix catapult_twin``).
PREFIX_ONLY = "from ament_index_python.packages import get_package_prefix; print(get_package_prefix('catapult_twin'))"


def checkout_files() -> list[Path]:
    """The files a clean clone has (tracked, or new and not ignored), relative to the repo."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"], cwd=REPO, capture_output=True, text=True, timeout=30, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        files = []
        for name in SOURCES:
            path = REPO / name
            files += [p.relative_to(REPO) for p in path.rglob("*") if p.is_file() and "__pycache__" not in p.parts] if path.is_dir() else [Path(name)]
        return files
    return [Path(p) for p in out.split("\0") if p and (REPO / p).is_file()]


def clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in FOREIGN}
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"  # the venv's python and colcon
    return env


def in_sourced_shell(ws: Path, command: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    """``command`` in a fresh bash that sourced only ``ws/install/setup.bash``, with the
    variables of FOREIGN removed (``env -u``) as a user's clean shell has them."""
    unset = [f"-u{k}" for k in FOREIGN]
    return subprocess.run(
        ["env", *unset, "bash", "-c", f"source install/setup.bash && {command}"], cwd=ws, env=env, capture_output=True, text=True, timeout=60
    )


@pytest.mark.process
@pytest.mark.slow
@pytest.mark.timeout(360)  # the colcon build's own 300 s subprocess bound, and the checks after it
def test_colcon_identifies_builds_and_ros_finds_the_package(tmp_path):
    ws = tmp_path / "ws"
    src = ws / "src" / "catapult_twin"
    for rel in checkout_files():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / rel, src / rel)
    colcon = str(Path(sys.executable).with_name("colcon"))
    env = clean_env()

    # 1. colcon takes it for a ROS ament_python package (not "(python)": a manifest it could not parse)
    listed = subprocess.run([colcon, "list", "--base-paths", "src"], cwd=ws, env=env, capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0, listed.stderr
    rows = [line.split("\t") for line in listed.stdout.splitlines()]
    assert rows == [["catapult_twin", "src/catapult_twin", "(ros.ament_python)"]], f"colcon list:\n{listed.stdout}{listed.stderr}"

    # 2. the build (the README adds --packages-select, of colcon-package-selection, not installed here)
    run = subprocess.run(
        [colcon, "build", "--base-paths", "src", "--event-handlers", "console_direct-"], cwd=ws, env=env, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 0, f"colcon build failed:\n{run.stdout[-4000:]}\n{run.stderr[-4000:]}"
    prefix = ws / "install" / "catapult_twin"
    share = prefix / "share" / "catapult_twin"
    for data in ("package.xml", "config/catapult.params.yaml", "config/paper_50kg.yaml", "launch/sim.launch.py", "scenarios/nominal_launch.yaml"):
        assert (share / data).is_file(), f"share/catapult_twin/{data} not installed"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "catapult_twin").is_file()

    # 3. a fresh shell that sourced only the workspace: the package is found through the ament index
    found = in_sourced_shell(ws, f"{sys.executable} -c {shlex.quote(PROBE)}", env)
    assert found.returncode == 0, f"not found after sourcing install/setup.bash:\n{found.stderr[-3000:]}"
    got = json.loads(found.stdout.strip().splitlines()[-1])
    assert got["ament_prefix_path"] and str(prefix) in got["ament_prefix_path"].split(":"), got
    assert Path(got["prefix"]) == prefix and Path(got["share"]) == share, got
    assert set(EXECUTABLES) <= set(got["executables"]), f"lib/catapult_twin has {got['executables']}: ros2 run needs {EXECUTABLES}"
    assert Path(got["module"]).is_relative_to(prefix), f"imported {got['module']}, not the install space's"

    # 4. the executables the index points at run (what `ros2 run catapult_twin sim --help` starts)
    for name, words in (("sim", "catapult"), ("replay", "MCAP")):
        command = f'"$({sys.executable} -c {shlex.quote(PREFIX_ONLY)})/lib/catapult_twin/{name}" --help'
        helped = in_sourced_shell(ws, command, env)
        assert helped.returncode == 0 and words in helped.stdout, f"{name} --help: {helped.returncode}\n{helped.stdout}\n{helped.stderr}"
