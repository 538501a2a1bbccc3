"""``colcon build`` of the package (colcon from PyPI) into a temp install space: the layout
``ros2 run catapult_twin sim`` needs, and ament_index finds the package."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: What the package consists of (copied like a checkout into a workspace's src/).
SOURCES = ("catapult_twin", "config", "launch", "msg_docs", "scenarios", "resource", "package.xml", "setup.py", "setup.cfg", "README.md")


@pytest.mark.process
@pytest.mark.slow
def test_colcon_build_install_layout(tmp_path):
    src = tmp_path / "ws" / "src" / "catapult_twin"
    src.mkdir(parents=True)
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif path.exists():
            shutil.copy2(path, src / name)
    ws = tmp_path / "ws"
    colcon = Path(sys.executable).with_name("colcon")
    env = dict(os.environ)
    env.pop("AMENT_PREFIX_PATH", None)
    env.pop("COLCON_PREFIX_PATH", None)
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"  # the venv's python for setup.py
    run = subprocess.run(
        [str(colcon), "build", "--base-paths", "src", "--event-handlers", "console_direct-"],
        cwd=ws, env=env, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, f"colcon build failed:\n{run.stdout[-4000:]}\n{run.stderr[-4000:]}"
    prefix = ws / "install" / "catapult_twin"
    assert (prefix / "lib" / "catapult_twin" / "sim").is_file(), "no lib/catapult_twin/sim (ros2 run looks there)"
    share = prefix / "share" / "catapult_twin"
    assert (share / "package.xml").is_file()
    assert (share / "config" / "catapult.params.yaml").is_file()
    assert (share / "config" / "paper_50kg.yaml").is_file()
    assert (share / "launch" / "sim.launch.py").is_file()
    assert (share / "scenarios" / "nominal_launch.yaml").is_file(), "the shipped scenarios are share data"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "catapult_twin").is_file()

    probe = (
        "from ament_index_python.packages import get_package_share_directory, get_package_prefix;"
        "print(get_package_prefix('catapult_twin')); print(get_package_share_directory('catapult_twin'))"
    )
    env_ai = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    found = subprocess.run([sys.executable, "-c", probe], env=env_ai, capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    lines = found.stdout.split()
    assert Path(lines[0]) == prefix and Path(lines[1]) == share

    # the installed entry point runs (from the install space, not this checkout)
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env_run = dict(os.environ, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    helped = subprocess.run(
        [sys.executable, str(prefix / "lib" / "catapult_twin" / "sim"), "--help"],
        cwd=tmp_path, env=env_run, capture_output=True, text=True, timeout=60,
    )
    assert helped.returncode == 0 and "catapult" in helped.stdout, helped.stderr
