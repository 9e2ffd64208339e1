"""Shared fixtures: the real t2reward server, started from its binary when built."""

from __future__ import annotations

import os

# Torch reads this when it loads; the machine has 2 cores shared by every test.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import multiprocessing  # noqa: E402
import urllib.request  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from tools.server_process import ServerProcess, find_binary  # noqa: E402

BINARY = find_binary()

# Sub-env processes (SubprocVecEnv, AsyncVectorEnv with start method "forkserver") are
# forked from one server process that imports these once, when it starts, instead of
# each importing torch (through SB3's worker) and pybullet on 2 shared cores.
multiprocessing.set_forkserver_preload(
    [
        "pybullet",
        "stable_baselines3.common.vec_env.subproc_vec_env",
        "gymnasium.vector.async_vector_env",
        "t2reward.envs.place_same_color",
        "t2reward.envs.stack_tower",
        "t2reward.envs.make_line",
        "t2reward.envs.cleanup_desk",
    ]
)

requires_server = pytest.mark.skipif(
    BINARY is None,
    reason="no t2reward binary: build it (cargo build --release -p t2reward-server) or set T2REWARD_BIN",
)
"""Marks tests that need the real server binary; they skip only when it is missing."""


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> ServerProcess:
    """Starts ``t2reward serve --vlm rules`` on free loopback ports, waits until
    ``t2reward health`` reports SERVING, and stops it after the session."""
    if BINARY is None:
        pytest.skip("no t2reward binary: build it or set T2REWARD_BIN")
    log = Path(tmp_path_factory.mktemp("server")) / "t2reward.log"
    with ServerProcess(BINARY, log=log) as server:
        yield server


@pytest.fixture(scope="session")
def server_address(server) -> str:
    """The session server's gRPC address."""
    return server.grpc_addr


def metrics(server) -> dict[str, float]:
    """The server's Prometheus samples, by name with labels."""
    with urllib.request.urlopen(f"http://{server.metrics_addr}/metrics", timeout=5) as response:
        text = response.read().decode()
    samples = {}
    for line in text.splitlines():
        if line and not line.startswith("#"):
            name, value = line.rsplit(" ", 1)
            samples[name] = float(value)
    return samples


def pytest_report_header(config):
    return f"t2reward binary: {BINARY or 'not built'}"
