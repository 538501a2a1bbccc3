"""The test runs' ROS domains: two runs on one machine never hold the same ROS_DOMAIN_ID."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import conftest
import pytest

HERE = Path(__file__).resolve().parent


def _claim_in_other_process(base: int) -> int:
    code = "import conftest; print(conftest.claim_domain())"
    env = dict(os.environ, CATAPULT_TEST_DOMAIN=str(base), PYTHONPATH=str(HERE))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60, check=True)
    return int(out.stdout.strip())


@pytest.mark.process
def test_a_claimed_domain_is_not_given_to_another_run():
    mine = conftest.claim_domain()
    try:
        # The other run starts its search exactly at the domain this one holds.
        theirs = _claim_in_other_process(mine)
        assert theirs != mine, f"both runs got ROS_DOMAIN_ID {mine}"
        assert 1 <= theirs <= 101
    finally:
        conftest.release_domain(mine)
    # Released: the other run may take it now.
    assert _claim_in_other_process(mine) == mine
