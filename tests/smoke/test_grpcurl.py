"""What the README shows with grpcurl works against the built binary: services listed
through reflection (grpcurl 1.8 speaks reflection v1alpha), the API described with
its comments, health SERVING, and an episode opened, fed and closed with JSON."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tools.server_process import ServerProcess, find_binary

BINARY = find_binary()
GRPCURL = shutil.which("grpcurl") or str(Path(sys.executable).with_name("grpcurl"))

pytestmark = pytest.mark.skipif(BINARY is None, reason="no t2reward binary: build it or set T2REWARD_BIN")


@pytest.fixture(scope="module")
def address():
    with ServerProcess(BINARY) as server:
        yield server.grpc_addr


def grpcurl(address: str, *args: str, data: dict | None = None) -> subprocess.CompletedProcess:
    command = [GRPCURL, "-plaintext"]
    if data is not None:
        command += ["-d", json.dumps(data)]
    return subprocess.run([*command, address, *args], capture_output=True, text=True, timeout=30)


def test_grpcurl_lists_the_services(address):
    listed = grpcurl(address, "list")
    assert listed.returncode == 0, listed.stderr
    assert set(listed.stdout.split()) >= {"t2reward.v1.RewardService", "grpc.health.v1.Health"}


def test_grpcurl_describes_the_documented_api(address):
    described = grpcurl(address, "describe", "t2reward.v1.RewardService")
    assert described.returncode == 0, described.stderr
    for rpc in ("OpenEpisode", "StreamFrames", "PushFrames", "Recheck", "GetEpisode", "CloseEpisode"):
        assert f"rpc {rpc} (" in described.stdout
    assert "// Opens an episode: runs the setup" in described.stdout, "the proto comments reach grpcurl"


def test_grpcurl_calls_health(address):
    health = grpcurl(address, "grpc.health.v1.Health/Check", data={"service": ""})
    assert health.returncode == 0, health.stderr
    assert json.loads(health.stdout) == {"status": "SERVING"}


def test_the_readme_episode_round_trip(address):
    opened = grpcurl(
        address,
        "t2reward.v1.RewardService/OpenEpisode",
        data={
            "task": "Put the red cube in the red bowl",
            "image_size": {"width": 640, "height": 480},
            "initial_detections": [
                {"label": "red cube", "box": {"x1": 100, "y1": 300, "x2": 130, "y2": 330}},
                {"label": "red bowl", "box": {"x1": 400, "y1": 250, "x2": 500, "y2": 330}},
            ],
            "filter": {"seed": 7},
        },
    )
    assert opened.returncode == 0, opened.stderr
    episode = json.loads(opened.stdout)["episodeId"]
    cube = {"label": "red cube", "box": {"x1": 435, "y1": 275, "x2": 465, "y2": 305}}
    bowl = {"label": "red bowl", "box": {"x1": 400, "y1": 250, "x2": 500, "y2": 330}}
    frames = [{"index": i, "detections": [cube, bowl], "decision": i == 8} for i in range(1, 9)]
    pushed = grpcurl(address, "t2reward.v1.RewardService/PushFrames", data={"episode_id": episode, "frames": frames})
    assert pushed.returncode == 0, pushed.stderr
    reply = json.loads(pushed.stdout)
    assert [u["frameIndex"] for u in reply["updates"]] == ["8"]
    assert reply["updates"][0]["hHat"][0] > 0.5, reply

    swapped = {"label": "red cube", "box": {"x1": 465, "y1": 275, "x2": 435, "y2": 305}}
    bad = grpcurl(
        address,
        "t2reward.v1.RewardService/PushFrames",
        data={"episode_id": episode, "frames": [{"index": 9, "detections": [swapped]}]},
    )
    assert bad.returncode != 0
    assert "Code: InvalidArgument" in bad.stderr
    assert "frame 9: detections[0].box: corners must satisfy x1 < x2 and y1 < y2" in bad.stderr

    closed = grpcurl(address, "t2reward.v1.RewardService/CloseEpisode", data={"episode_id": episode})
    assert closed.returncode == 0, closed.stderr
    assert json.loads(closed.stdout)["summary"]["frames"] == "8"
    gone = grpcurl(address, "t2reward.v1.RewardService/GetEpisode", data={"episode_id": episode})
    assert "Code: NotFound" in gone.stderr
