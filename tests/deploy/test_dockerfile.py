"""The Dockerfile: lint-clean, multi-stage with a cached dependency layer, a non-root
runtime whose files come from the build context that .dockerignore lets through, and
whose environment and command start the real server."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib
from dockerignore import DockerIgnore

from conftest import host_args, image_environment


def hadolint() -> str:
    path = Path(sys.executable).parent / "hadolint"
    assert path.is_file(), f"hadolint not in {path.parent}: pip install -r tests/deploy/requirements.txt"
    return str(path)


def test_hadolint_reports_nothing_at_any_severity(repo):
    lint = subprocess.run(
        [hadolint(), "--failure-threshold", "style", "--format", "json", str(repo / "Dockerfile")],
        capture_output=True,
        text=True,
    )
    assert lint.returncode == 0 and json.loads(lint.stdout or "[]") == [], lint.stdout + lint.stderr


def test_hadolint_does_lint(tmp_path):
    # The check above means something only if this hadolint reports real findings.
    bad = tmp_path / "Dockerfile"
    bad.write_text("FROM debian\nRUN apt-get install -y curl\n")
    lint = subprocess.run([hadolint(), "--format", "json", str(bad)], capture_output=True, text=True)
    codes = {finding["code"] for finding in json.loads(lint.stdout)}
    assert lint.returncode != 0 and {"DL3006", "DL3008"} <= codes, lint.stdout


def test_dependencies_build_in_their_own_layer_before_the_sources(image):
    builder = next(stage for stage in image.stages if "AS builder" in stage[0]["value"])
    steps = [(i["instruction"], i["value"]) for i in builder[1:]]
    cook = next(n for n, (kind, value) in enumerate(steps) if kind == "RUN" and "cargo chef cook" in value)
    sources = next(n for n, (kind, value) in enumerate(steps) if kind == "COPY" and value.startswith(". "))
    build = next(n for n, (kind, value) in enumerate(steps) if kind == "RUN" and "cargo build" in value)
    assert steps[0] == ("COPY", "--from=planner /src/recipe.json recipe.json")
    assert cook < sources < build
    assert "--release" in steps[cook][1] and "--release" in steps[build][1]
    assert "--locked" in steps[build][1] and "--bin t2reward" in steps[build][1]


def test_the_runtime_is_slim_and_runs_as_a_non_root_user(image):
    base = image.runtime[0]["value"]
    assert re.match(r"(gcr\.io/distroless/cc-debian\d+|docker\.io/library/debian:\S+-slim)\b", base), base
    user = image.one("USER").split(":")[0]
    assert user not in ("root", "0") and (not user.isdigit() or int(user) >= 1000), user
    # Only the binary comes from the build stages; nothing else of the toolchain.
    assert image.instructions("COPY")[0] == "--from=builder /out/t2reward /usr/local/bin/t2reward"
    assert image.exec_form("ENTRYPOINT") == ["/usr/local/bin/t2reward"]


def test_ports_listen_on_all_interfaces_inside_and_are_exposed(image):
    env = image.env()
    grpc = env["T2REWARD_GRPC_ADDR"]
    metrics = env["T2REWARD_METRICS_ADDR"]
    assert grpc.startswith("0.0.0.0:") and metrics.startswith("0.0.0.0:")
    assert image.exposed_ports() == {int(grpc.rsplit(":", 1)[1]), int(metrics.rsplit(":", 1)[1])}


def test_healthcheck_asks_the_grpc_health_service_on_the_grpc_port(image):
    options, command = image.healthcheck()
    assert command[:2] == ["/usr/local/bin/t2reward", "health"]
    addr = command[command.index("--addr") + 1]
    assert addr.rsplit(":", 1)[1] == image.env()["T2REWARD_GRPC_ADDR"].rsplit(":", 1)[1]
    assert set(options) >= {"interval", "timeout", "start-period", "retries"}


def test_prompts_are_baked_where_the_image_config_reads_them(image, repo):
    files = image.runtime_files(repo)
    config_path = image.exec_form("CMD")[image.exec_form("CMD").index("--config") + 1]
    config = tomllib.loads(image.to_repo(config_path, repo).read_text())
    prompt_dir = config["vlm"]["prompt_dir"]
    templates = repo / "crates" / "vlm" / "prompts"
    assert image.to_repo(prompt_dir, repo) == templates
    assert sorted(p.name for p in templates.glob("*.j2")), "no templates in crates/vlm/prompts/"
    assert files[prompt_dir] == templates


def test_the_build_context_holds_everything_the_build_reads(repo, image):
    ignore = DockerIgnore.read(repo / ".dockerignore")
    # What the Dockerfile copies from the context.
    for sources, _ in image.context_copies():
        for source in sources:
            if source != ".":
                assert not ignore.excludes(source), f"COPY {source} is excluded by .dockerignore"
    # Every workspace manifest and source, and every file a crate embeds at build time
    # (include_str!/include_bytes!, the protos of build.rs).
    needed = [repo / "Cargo.toml", repo / "Cargo.lock", *sorted((repo / "proto").rglob("*.proto"))]
    for crate in sorted((repo / "crates").iterdir()):
        if not (crate / "Cargo.toml").is_file():
            continue
        needed.append(crate / "Cargo.toml")
        for source in sorted(crate.rglob("*.rs")):
            if "target" in source.relative_to(crate).parts:
                continue
            needed.append(source)
            for embedded in re.findall(r'include_(?:str|bytes)!\(\s*"([^"]+)"', source.read_text()):
                needed.append((source.parent / embedded).resolve())
    missing = [str(path.relative_to(repo)) for path in needed if ignore.excludes(str(path.relative_to(repo)))]
    assert missing == [], f"left out of the build context: {missing}"
    assert len(needed) > 20


def test_the_build_context_leaves_out_build_output_and_unrelated_trees(repo):
    ignore = DockerIgnore.read(repo / ".dockerignore")
    for path in [
        "target/debug/t2reward",
        ".venv/bin/python",
        ".git/HEAD",
        "python/t2reward/__init__.py",
        "crates/filter/target/debug/x",
        "deploy/k8s/deployment.yaml",
    ]:
        assert ignore.excludes(path), f"{path} would be sent to the builder"


def test_the_images_command_and_environment_start_the_server(image, repo, start_server):
    args = host_args(image.exec_form("CMD"), image, repo)
    server = start_server(args, image_environment(image, repo))
    assert server.health("t2reward.v1.RewardService").returncode == 0
    # The healthcheck's own command, aimed at this server, passes too.
    _, command = image.healthcheck()
    addr_at = command.index("--addr") + 1
    check = [str(server.binary), *command[1:addr_at], server.grpc_addr, *command[addr_at + 1 :]]
    health = subprocess.run(check, capture_output=True, text=True, timeout=10)
    assert health.returncode == 0 and health.stdout.strip() == "SERVING", health.stderr
    assert server.stop() == 0


@pytest.mark.parametrize(
    "pattern,path,excluded",
    [
        ("*\n!crates/\ncrates/*/target/", "crates/vlm/src/lib.rs", False),
        ("*\n!crates/\ncrates/*/target/", "crates/vlm/target/x", True),
        ("*\n!crates/", "Cargo.toml", True),
        ("**/*.pyc", "a/b/c.pyc", True),
        ("docs/*.md", "docs/sub/x.md", False),
        ("", "anything", False),
    ],
)
def test_dockerignore_matching_follows_docker(pattern, path, excluded):
    assert DockerIgnore(pattern).excludes(path) is excluded
