"""The ``t2reward`` server binary as a child process on free loopback ports, for tests,
benchmarks and scripts that need a real server::

    from tools.server_process import ServerProcess, find_binary

    with ServerProcess(find_binary()) as server:
        client = t2reward.Client(server.grpc_addr)

The process is started with the given arguments (``serve --vlm rules`` by default) and
``--grpc-addr``/``--metrics-addr`` on free ports, waited for until ``t2reward health`` reports SERVING, and stopped
with SIGTERM, as a container runtime stops it.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
"""The source checkout these tools belong to."""

BINARY_VARIABLE = "T2REWARD_BIN"


def find_binary(repo: Path = REPO) -> Path | None:
    """``$T2REWARD_BIN`` when set (None if it names no file); else the newer of
    ``target/release/t2reward`` and ``target/debug/t2reward`` under ``repo``; None
    when neither is built."""
    given = os.environ.get(BINARY_VARIABLE)
    if given:
        return Path(given) if Path(given).is_file() else None
    built = [
        p for p in (repo / "target" / "release" / "t2reward", repo / "target" / "debug" / "t2reward") if p.is_file()
    ]
    return max(built, key=lambda p: p.stat().st_mtime, default=None)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def clean_environment(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment without any ``T2REWARD_*`` variable (they configure
    the server), plus ``extra``."""
    env = {key: value for key, value in os.environ.items() if not key.startswith("T2REWARD_")}
    env.update(extra or {})
    return env


class ServerProcess:
    """A running ``t2reward`` server. ``args`` follow the binary's name (default:
    ``serve`` with the offline ``rules`` planner); the address flags are appended, so
    they beat every other configuration layer. ``env`` defaults to
    :func:`clean_environment`; the log goes to ``log`` (default: a temporary file, removed
    by ``stop`` when the server exits cleanly, kept otherwise)."""

    def __init__(
        self,
        binary: Path | str,
        args: Sequence[str] = ("serve", "--vlm", "rules"),
        env: dict[str, str] | None = None,
        log: Path | None = None,
    ):
        self.binary = Path(binary)
        self.grpc_addr = f"127.0.0.1:{free_port()}"
        self.metrics_addr = f"127.0.0.1:{free_port()}"
        self.command = [
            str(self.binary),
            *args,
            "--grpc-addr",
            self.grpc_addr,
            "--metrics-addr",
            self.metrics_addr,
        ]
        self._owns_log = log is None
        if log is None:
            descriptor, name = tempfile.mkstemp(prefix="t2reward-", suffix=".log")
            os.close(descriptor)
            log = Path(name)
        self.log = log
        with log.open("wb") as out:
            self.process = subprocess.Popen(
                self.command, env=clean_environment() if env is None else env, stdout=out, stderr=subprocess.STDOUT
            )

    @property
    def address(self) -> str:
        """The gRPC address, ``host:port``."""
        return self.grpc_addr

    @property
    def pid(self) -> int:
        return self.process.pid

    def wait_serving(self, within: float = 30.0) -> ServerProcess:
        """Returns once health reports SERVING; raises if the process exits first or
        ``within`` seconds pass."""
        deadline = time.monotonic() + within
        while True:
            if self.process.poll() is not None:
                raise RuntimeError(
                    f"{' '.join(self.command)} exited with {self.process.returncode}:\n{self.log_text()}"
                )
            health = self.health()
            if health.returncode == 0:
                return self
            if time.monotonic() > deadline:
                raise RuntimeError(f"not SERVING within {within} s ({health.stderr.strip()}):\n{self.log_text()}")
            time.sleep(0.2)

    def health(self, service: str = "") -> subprocess.CompletedProcess:
        """``t2reward health`` against this server."""
        return subprocess.run(
            [str(self.binary), "health", "--addr", self.grpc_addr, "--timeout", "2s", "--service", service],
            capture_output=True,
            text=True,
            timeout=10,
        )

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")

    def stop(self, within: float = 60.0) -> int:
        """SIGTERM, then the exit code once the drain is over (SIGKILL and an error if
        it takes longer than ``within`` seconds)."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=within)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
                raise RuntimeError(f"no exit within {within} s of SIGTERM:\n{self.log_text()}") from None
        if self._owns_log and self.process.returncode == 0:
            # Nothing to look into: a log of its own is not left behind in the temp dir.
            self.log.unlink(missing_ok=True)
        return self.process.returncode

    def __enter__(self) -> ServerProcess:
        try:
            return self.wait_serving()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc: object) -> None:
        self.stop()
