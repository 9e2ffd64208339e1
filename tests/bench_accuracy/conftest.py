"""Fixtures of the accuracy harness's tests: the repository root on sys.path (for
``bench.accuracy``) and the real server, started from its binary."""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import pytest  # noqa: E402

from tools.server_process import ServerProcess, find_binary  # noqa: E402


@pytest.fixture(scope="session")
def server_address(tmp_path_factory):
    """``t2reward serve --vlm rules`` on free loopback ports, for the session (its log
    among pytest's temporary directories, not left in /tmp)."""
    binary = find_binary()
    if binary is None:
        pytest.skip(
            "no t2reward binary: set T2REWARD_BIN or build it "
            "(cargo build --release -p t2reward-server, or cargo build -p t2reward-server)"
        )
    with ServerProcess(binary, log=tmp_path_factory.mktemp("server") / "t2reward.log") as server:
        yield server.address
