"""A real Prometheus (the Debian package's binary) on 127.0.0.1, running the repo's
deploy/prometheus config with its t2reward job pointed at a local server."""

from __future__ import annotations

import copy
import glob
import shutil
import subprocess
import time
from pathlib import Path

import requests
import yaml

from tools.server_process import free_port


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise AssertionError(f"{name} is not installed: run scripts/install-test-deps")
    return path


def adapted_config(original: Path, metrics_addr: str) -> dict:
    """``original`` with a 1 s scrape and evaluation interval, its rule files made
    absolute, and only its ``t2reward`` job kept, scraping ``metrics_addr`` instead of
    discovering compose containers by DNS (nothing but loopback may be contacted)."""
    config = yaml.safe_load(original.read_text())
    jobs = {job["job_name"]: job for job in config["scrape_configs"]}
    assert "t2reward" in jobs, f"{original} has no t2reward job: {sorted(jobs)}"
    job = copy.deepcopy(jobs["t2reward"])
    for key in [key for key in job if key.endswith("_sd_configs") or key == "static_configs"]:
        del job[key]
    job["static_configs"] = [{"targets": [metrics_addr]}]
    config["global"].update(scrape_interval="1s", scrape_timeout="1s", evaluation_interval="1s")
    config["rule_files"] = [str(original.parent / pattern) for pattern in config.get("rule_files", [])]
    config["scrape_configs"] = [job]
    return config


def rule_files(config: dict) -> list[Path]:
    return sorted(Path(path) for pattern in config["rule_files"] for path in glob.glob(pattern))


class PrometheusProcess:
    """``prometheus`` on a free loopback port with ``config``, its TSDB in ``workdir``."""

    def __init__(self, config: dict, workdir: Path):
        self.config_path = workdir / "prometheus.yml"
        self.config_path.write_text(yaml.safe_dump(config))
        self.url = f"http://127.0.0.1:{free_port()}"
        self.log = workdir / "prometheus.log"
        self.command = [
            tool("prometheus"),
            f"--config.file={self.config_path}",
            f"--storage.tsdb.path={workdir / 'data'}",
            f"--web.listen-address={self.url.removeprefix('http://')}",
        ]
        with self.log.open("wb") as out:
            self.process = subprocess.Popen(self.command, stdout=out, stderr=subprocess.STDOUT)

    def wait_ready(self, within: float = 60.0) -> None:
        deadline = time.monotonic() + within
        while True:
            if self.process.poll() is not None:
                raise AssertionError(f"prometheus exited with {self.process.returncode}:\n{self.log_text()}")
            try:
                if requests.get(f"{self.url}/-/ready", timeout=2).status_code == 200:
                    return
            except requests.ConnectionError:
                pass
            if time.monotonic() > deadline:
                raise AssertionError(f"prometheus not ready within {within} s:\n{self.log_text()}")
            time.sleep(0.2)

    def api(self, path: str, **params) -> dict:
        reply = requests.get(f"{self.url}/api/v1/{path}", params=params, timeout=10)
        body = reply.json()
        assert body.get("status") == "success", f"{path} {params}: {reply.status_code} {body}"
        return body["data"]

    def query(self, expr: str) -> list:
        """The instant vector (or scalar) of ``expr`` now."""
        data = self.api("query", query=expr)
        return data["result"] if data["resultType"] == "vector" else [{"value": data["result"]}]

    def wait_for(self, expr: str, until, within: float = 60.0, what: str = "") -> list:
        """Polls ``expr`` until ``until(result)`` holds; fails after ``within`` seconds."""
        deadline = time.monotonic() + within
        while True:
            result = self.query(expr)
            if until(result):
                return result
            if time.monotonic() > deadline:
                raise AssertionError(f"{what or expr}: still {result} after {within} s\n{self.log_text()[-3000:]}")
            time.sleep(0.5)

    def log_text(self) -> str:
        return self.log.read_text(errors="replace")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
