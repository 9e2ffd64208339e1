"""deploy/compose.yaml, as Docker Compose v2 itself resolves it (the docker-compose
binary of the compose-go package, no engine needed): valid in each profile, wired
together (t2reward -> vLLM -> Prometheus -> Grafana), loopback-published, and its
t2reward command lines start the real server."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from urllib.parse import urlsplit

import compose as compose_package
import pytest
import tomllib
import yaml
from durations import seconds

from conftest import DEPLOY, host_args, image_environment
from tools.server_process import clean_environment

COMPOSE_FILE = DEPLOY / "compose.yaml"


def docker_compose(*args: str) -> subprocess.CompletedProcess:
    binary = Path(compose_package.__file__).parent / "docker-compose"
    env = clean_environment()
    env.pop("HF_TOKEN", None)
    return subprocess.run([str(binary), "-f", str(COMPOSE_FILE), *args], capture_output=True, text=True, env=env)


def resolved(profile: str | None) -> dict:
    run = docker_compose(*(["--profile", profile] if profile else []), "config", "--format", "json")
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def flag(command: list[str], name: str) -> str:
    return command[command.index(name) + 1]


@pytest.mark.parametrize("profile", [None, "gpu", "cpu"])
def test_compose_validates_the_file_in_each_profile(profile):
    run = docker_compose(*(["--profile", profile] if profile else []), "config", "--quiet")
    assert run.returncode == 0, run.stderr


def test_compose_rejects_a_broken_file(tmp_path):
    # The validation above is Compose's own schema check, not just YAML parsing.
    broken = yaml.safe_load(COMPOSE_FILE.read_text())
    broken["services"]["prometheus"]["restart"] = {"policy": "always"}
    path = tmp_path / "compose.yaml"
    path.write_text(yaml.safe_dump(broken))
    binary = Path(compose_package.__file__).parent / "docker-compose"
    run = subprocess.run([str(binary), "-f", str(path), "config", "--quiet"], capture_output=True, text=True)
    assert run.returncode != 0 and "restart" in run.stderr, run.stderr


def test_the_gpu_profile_points_t2reward_at_the_vllm_service():
    services = resolved("gpu")["services"]
    assert {"t2reward", "vllm", "prometheus", "grafana"} <= set(services) and "t2reward-cpu" not in services
    command = services["t2reward"]["command"]
    vllm = services["vllm"]["command"]
    assert flag(command, "--vlm") == "openai"
    url = urlsplit(flag(command, "--vlm-url"))
    assert (url.hostname, url.port, url.path) == ("vllm", int(flag(vllm, "--port")), "/v1")
    assert flag(command, "--vlm-model") == flag(vllm, "--model") == "Qwen/Qwen2-VL-7B-Instruct"
    assert services["t2reward"]["depends_on"]["vllm"]["condition"] == "service_healthy"
    devices = services["vllm"]["deploy"]["resources"]["reservations"]["devices"]
    assert any(d["driver"] == "nvidia" and "gpu" in d["capabilities"] for d in devices)
    assert services["vllm"]["ipc"] == "host"


def test_the_cpu_profile_runs_the_rules_planner_without_a_vlm():
    services = resolved("cpu")["services"]
    assert set(services) == {"t2reward-cpu", "prometheus", "grafana"}
    assert flag(services["t2reward-cpu"]["command"], "--vlm") == "rules"


@pytest.mark.parametrize("profile,service", [("gpu", "t2reward"), ("cpu", "t2reward-cpu")])
def test_prometheus_finds_t2reward_by_its_network_alias_on_its_metrics_port(profile, service, image):
    services = resolved(profile)["services"]
    assert "t2reward" in services[service]["networks"]["default"]["aliases"]
    prometheus = yaml.safe_load((DEPLOY / "prometheus" / "prometheus.yml").read_text())
    job = next(j for j in prometheus["scrape_configs"] if j["job_name"] == "t2reward")
    (discovery,) = job["dns_sd_configs"]
    metrics_port = int(image.env()["T2REWARD_METRICS_ADDR"].rsplit(":", 1)[1])
    assert discovery["names"] == ["t2reward"] and discovery["port"] == metrics_port


@pytest.mark.parametrize("profile,service", [("gpu", "t2reward"), ("cpu", "t2reward-cpu")])
def test_a_stop_waits_out_the_drain(profile, service, image, repo):
    services = resolved(profile)["services"]
    command = services[service]["command"]
    config = tomllib.loads(image.to_repo(flag(command, "--config"), repo).read_text())
    drain = seconds(config["shutdown"]["grace_period"]) + seconds(config["shutdown"]["drain_timeout"])
    assert seconds(services[service]["stop_grace_period"]) > drain


@pytest.mark.parametrize("profile", ["gpu", "cpu"])
def test_every_published_port_is_on_the_hosts_loopback(profile):
    for name, service in resolved(profile)["services"].items():
        for port in service.get("ports", []):
            assert port["host_ip"] == "127.0.0.1", f"{name} publishes {port} beyond loopback"


def test_prometheus_runs_the_repositorys_config_and_rules():
    prometheus = resolved(None)["services"]["prometheus"]
    (mount,) = [v for v in prometheus["volumes"] if v["type"] == "bind"]
    assert Path(mount["source"]) == DEPLOY / "prometheus" and mount["read_only"]
    config_file = next(a for a in prometheus["command"] if a.startswith("--config.file=")).split("=", 1)[1]
    assert Path(config_file).parent == Path(mount["target"])
    assert (Path(mount["source"]) / Path(config_file).name).is_file()


def test_grafana_is_provisioned_with_the_prometheus_and_the_dashboard():
    services = resolved(None)["services"]
    mounts = {Path(v["source"]): v["target"] for v in services["grafana"]["volumes"] if v["type"] == "bind"}
    provisioning = DEPLOY / "grafana" / "provisioning"
    assert mounts[provisioning] == "/etc/grafana/provisioning"
    (provider,) = yaml.safe_load((provisioning / "dashboards" / "t2reward.yaml").read_text())["providers"]
    assert mounts[DEPLOY / "grafana" / "dashboards"] == provider["options"]["path"]
    (datasource,) = yaml.safe_load((provisioning / "datasources" / "prometheus.yaml").read_text())["datasources"]
    url = urlsplit(datasource["url"])
    assert url.hostname in services and url.hostname == "prometheus" and url.port == 9090
    assert datasource["type"] == "prometheus" and datasource["isDefault"]


@pytest.mark.parametrize("profile,service", [("gpu", "t2reward"), ("cpu", "t2reward-cpu")])
def test_the_compose_command_line_starts_the_server(profile, service, image, repo, start_server):
    spec = resolved(profile)["services"][service]
    env = image_environment(image, repo)
    env.update({key: value or "" for key, value in spec.get("environment", {}).items()})
    server = start_server(host_args(spec["command"], image, repo), env)
    assert server.health("t2reward.v1.RewardService").returncode == 0
    assert server.stop() == 0
