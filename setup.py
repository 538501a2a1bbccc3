"""ament_python package setup for catapult_twin."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "catapult_twin"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/msg_docs", sorted(glob("msg_docs/*.md"))),
        (f"share/{PACKAGE}/scenarios", sorted(glob("scenarios/*.yaml"))),
    ],
    install_requires=["setuptools"],
    # Optional: Dask clusters (--dask), Sobol indices (--sobol), Parquet output of the studies.
    extras_require={"studies": ["dask[distributed]>=2024.1", "distributed>=2024.1", "SALib>=1.5", "pyarrow>=15"]},
    zip_safe=True,
    maintainer="catapult_twin developers",
    maintainer_email="catapult-twin@example.com",
    description="Digital twin of a pneumatic UAV catapult: real-time ROS 2 node, MAVLink, MCAP logs.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "catapult-twin = catapult_twin.cli.app:main",
            "sim = catapult_twin.node.main:main",
            "replay = catapult_twin.cli.replay:main",
        ],
        # the test kit's fixture (catapult_twin.client.pytest_plugin); off with -p no:catapult_twin
        "pytest11": ["catapult_twin = catapult_twin.client.pytest_plugin"],
    },
)
