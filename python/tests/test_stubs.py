"""The checked-in gRPC stubs match what protoc generates from proto/ now."""

import shutil
from pathlib import Path

from tools import stubgen


def test_checked_in_stubs_are_fresh():
    problems = stubgen.stale_files()
    assert problems == [], "stale stubs, run `python -m tools.stubgen`: " + "; ".join(problems)


def test_staleness_is_detected_when_the_proto_changes(tmp_path: Path):
    # A copy of the proto tree with one extra field must make the stubs stale, or the
    # freshness check above could never fail.
    proto_copy = tmp_path / "proto"
    shutil.copytree(stubgen.PROTO_ROOT, proto_copy)
    reward = proto_copy / "t2reward" / "v1" / "reward.proto"
    reward.write_text(reward.read_text() + "\nmessage AddedForTheTest { string x = 1; }\n")
    problems = stubgen.stale_files(proto_root=proto_copy)
    assert "differs: t2reward/v1/reward_pb2.py" in problems


def test_stubs_import_against_the_pinned_runtime():
    from t2reward.v1 import reward_pb2, reward_pb2_grpc

    frame = reward_pb2.Frame(index=7, decision=True)
    frame.detections.add(label="red cube", box=reward_pb2.BoundingBox(x1=1, y1=2, x2=3, y2=4))
    assert reward_pb2.Frame.FromString(frame.SerializeToString()) == frame
    assert hasattr(reward_pb2_grpc, "RewardServiceStub")
