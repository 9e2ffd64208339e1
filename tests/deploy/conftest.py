"""Fixtures of the deploy tests: the repository's deploy files, the real server binary
(tests that run it skip, with the reason, only when it is not built) and a real
Prometheus scraping it on loopback."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from episode_traffic import EpisodeTraffic
from image_layout import ImageLayout
from prometheus_process import PrometheusProcess, adapted_config

from tools.server_process import ServerProcess, clean_environment

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
BINARY = Path(os.environ.get("T2REWARD_BIN") or REPO / "target" / "debug" / "t2reward")


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def image() -> ImageLayout:
    return ImageLayout.read(REPO / "Dockerfile")


@pytest.fixture(scope="session")
def compose() -> dict:
    return yaml.safe_load((DEPLOY / "compose.yaml").read_text())


@pytest.fixture(scope="session")
def binary() -> Path:
    if not BINARY.is_file():
        pytest.skip(
            f"no t2reward binary at {BINARY}: build it (cargo build -p t2reward-server --bin t2reward) "
            "or set T2REWARD_BIN"
        )
    return BINARY


@pytest.fixture
def start_server(binary, tmp_path):
    """Starts ``t2reward`` with the given arguments and environment on loopback ports
    (the --grpc-addr/--metrics-addr flags beat every other layer) and waits for
    SERVING; stops every server it started at the end of the test."""
    started: list[ServerProcess] = []

    def start(args: list[str], env: dict[str, str] | None = None) -> ServerProcess:
        log = tmp_path / f"t2reward-{len(started)}.log"
        server = ServerProcess(binary, args, clean_environment(env), log)
        started.append(server)
        server.wait_serving()
        return server

    yield start
    for server in started:
        server.stop()


def loopback(env: dict[str, str]) -> dict[str, str]:
    """``env`` with every 0.0.0.0 listen address moved to 127.0.0.1 (same port): the
    tests' --grpc-addr/--metrics-addr flags override them anyway, and nothing here may
    listen beyond loopback even if they did not."""
    return {key: value.replace("0.0.0.0:", "127.0.0.1:") for key, value in env.items()}


def image_environment(image: ImageLayout, repo: Path) -> dict[str, str]:
    """The image's ENV (on loopback), plus the image's prompt directory mapped to the
    repository's copy of it (what the runtime stage COPYs there)."""
    env = loopback(image.env())
    env["T2REWARD_VLM__PROMPT_DIR"] = str(image.to_repo("/etc/t2reward/prompts", repo))
    return env


def host_args(args: list[str], image: ImageLayout, repo: Path, mounts: dict[str, Path] | None = None) -> list[str]:
    """``args`` with every image path (or mounted path) replaced by the repository file
    behind it, so a container's command line runs the real binary on this host."""
    mounts = mounts or {}
    out = []
    for arg in args:
        if arg in mounts:
            out.append(str(mounts[arg]))
        elif arg.startswith("/etc/t2reward/"):
            out.append(str(image.to_repo(arg, repo)))
        else:
            out.append(arg)
    return out


@dataclass
class MonitoredServer:
    server: ServerProcess
    prometheus: PrometheusProcess
    traffic: EpisodeTraffic


@pytest.fixture(scope="session")
def monitored(binary, image, compose, tmp_path_factory):
    """The compose cpu profile's t2reward (its command line, the image's config and
    environment) and the compose Prometheus config scraping it every second, with one
    episode open and 40 frames applied: 30 by PushFrames, 10 by StreamFrames."""
    workdir = tmp_path_factory.mktemp("monitored")
    args = host_args(compose["services"]["t2reward-cpu"]["command"], image, REPO)
    server = ServerProcess(binary, args, clean_environment(image_environment(image, REPO)), workdir / "t2reward.log")
    prometheus = None
    try:
        server.wait_serving()
        config = adapted_config(DEPLOY / "prometheus" / "prometheus.yml", server.metrics_addr)
        prometheus = PrometheusProcess(config, workdir)
        prometheus.wait_ready()
        traffic = EpisodeTraffic(server.grpc_addr)
        for _ in range(3):
            traffic.push(10, total=40)
        traffic.stream(10, total=40)
        yield MonitoredServer(server, prometheus, traffic)
    finally:
        if prometheus is not None:
            prometheus.stop()
        server.stop()


def pytest_report_header(config):
    return f"t2reward binary for the deploy tests: {BINARY if BINARY.is_file() else 'not built'}"
