"""The two servers the performance benches measure, as child processes on loopback
ports: ``t2reward serve --vlm rules`` (through :mod:`tools.server_process`, as the
tests start it) and the numpy peer (``python -m bench.peer.peer_server``). Each is
returned once it serves and is stopped with SIGTERM, as a container runtime stops it."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from tools.server_process import REPO, ServerProcess, clean_environment

__all__ = ["REPO", "PeerProcess", "ServerProcess", "start_peer", "start_t2reward"]


def start_t2reward(binary: Path, log: Path, within: float = 60.0) -> ServerProcess:
    """``t2reward serve --vlm rules`` on free loopback ports, once health says SERVING."""
    server = ServerProcess(binary, log=log)
    try:
        return server.wait_serving(within)
    except BaseException:
        server.stop()
        raise


class PeerProcess:
    """The numpy peer; ``address`` is known once its log says where it listens."""

    LISTENING = re.compile(r"peer listening on (127\.0\.0\.1:\d+)")

    def __init__(self, log: Path):
        self.log = log
        self.address = ""
        self.command = [sys.executable, "-m", "bench.peer.peer_server", "--addr", "127.0.0.1:0"]
        with log.open("wb") as out:
            self.process = subprocess.Popen(
                self.command, cwd=REPO, env=clean_environment(), stdout=out, stderr=subprocess.STDOUT
            )

    @property
    def pid(self) -> int:
        return self.process.pid

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_listening(self, within: float) -> PeerProcess:
        deadline = time.monotonic() + within
        while not (found := self.LISTENING.search(self.log_text())):
            if self.process.poll() is not None:
                raise RuntimeError(f"the peer exited with {self.process.returncode}:\n{self.log_text()}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the peer was not listening within {within} s:\n{self.log_text()}")
            time.sleep(0.1)
        self.address = found.group(1)
        return self

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def start_peer(log: Path, within: float = 60.0) -> PeerProcess:
    """The numpy peer on a free loopback port, once it listens."""
    peer = PeerProcess(log)
    try:
        return peer.wait_listening(within)
    except BaseException:
        peer.stop()
        raise
