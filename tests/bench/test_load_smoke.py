"""``t2reward-load`` against the real server and against the numpy peer, both started
here on loopback ports: a few episodes, on one stream each and stepped two at a time
as vectorised actors (``--batch``), every frame counted by the server, every decision
answered, the report's fields filled in (the t2reward server's own latency too). No
timing is asserted."""

from __future__ import annotations

import json
import subprocess

import bench_repo
import pytest

EPISODES = 5
FRAMES = 20
# Five episodes two at a time: actors of 2, 2 and 1.
BATCH = 2


@pytest.fixture(params=["t2reward", "peer"])
def server(request, tmp_path):
    if request.param == "t2reward":
        binary = bench_repo.built_binary("t2reward", "T2REWARD_BIN")
        process = bench_repo.start_t2reward(binary, tmp_path / "t2reward.log")
    else:
        process = bench_repo.start_peer(tmp_path / "peer.log")
    yield process
    process.stop()


@pytest.mark.parametrize("batch", [0, BATCH])
def test_load_generator_reports_every_frame_it_sent(server, batch):
    load = bench_repo.built_binary("t2reward-load", "T2REWARD_LOAD_BIN")
    command = [
        str(load), "--addr", server.address, "--episodes", str(EPISODES), "--frames-per-episode", str(FRAMES),
        "--connections", "2", "--server-pid", str(server.pid), "--duration", "60s", "--json",
        "--batch", str(batch),
    ]  # fmt: skip
    metrics_addr = getattr(server, "metrics_addr", None)
    if metrics_addr:
        command += ["--metrics-addr", metrics_addr]
    if isinstance(server, bench_repo.PeerProcess):
        # The numpy peer runs Algorithm 1 only.
        command += ["--motion", "paper"]
    run = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr + run.stdout
    report = json.loads(run.stdout)
    assert report["problems"] == []
    assert report["settings"]["batch"] == batch
    assert report["frames_sent"] == report["frames_applied"] == EPISODES * FRAMES
    assert report["rewards"] == EPISODES * FRAMES
    latency = report["latency"]
    # One sample per frame after the first of each stream; batched, one per vector step
    # of each actor.
    actors = -(-EPISODES // batch) if batch else EPISODES
    assert latency["count"] == actors * (FRAMES - 1)
    assert 0 < latency["min_us"] <= latency["p50_us"] <= latency["p99_us"] <= latency["max_us"]
    assert report["frames_per_second"] > 0
    assert report["setup"]["per_call"]["count"] == EPISODES
    memory = report["memory"]
    assert memory["server_pid"] == server.pid
    assert memory["rss_before_bytes"] > 0 and memory["rss_after_stream_bytes"] > 0
    server_side = report.get("server_latency")
    if metrics_addr:
        assert server_side["path"] == ("batch" if batch else "stream")
        assert 0 < server_side["count"] <= EPISODES * FRAMES
        assert 0 < server_side["p50_us"] <= server_side["p99_us"]
    else:
        assert server_side is None


def test_load_generator_refuses_addresses_beyond_loopback():
    load = bench_repo.built_binary("t2reward-load", "T2REWARD_LOAD_BIN")
    run = subprocess.run([str(load), "--addr", "192.0.2.1:50051"], capture_output=True, text=True, timeout=30)
    assert run.returncode != 0
    assert "not loopback" in run.stderr
