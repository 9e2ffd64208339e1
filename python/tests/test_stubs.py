"""The checked-in gRPC stubs match what the pinned protoc generates from proto/ now,
and load on every protobuf runtime the package's requirements allow."""

import re
import shutil
from pathlib import Path

import tomllib
from packaging.requirements import Requirement

from tools import stubgen

V1 = stubgen.PACKAGE_ROOT / "t2reward" / "v1"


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


def test_the_stubs_are_the_pinned_generators_and_check_no_runtime_version():
    # What makes them load on protobuf 4.21.6 to 7.x: gencode of protobuf 4.25 (protoc
    # 25), which has no ValidateProtobufRuntimeVersion call (protoc 27+ adds one that
    # refuses any older runtime), and gRPC code without a GRPC_GENERATED_VERSION check
    # (grpcio-tools 1.63+ adds one that refuses any older grpcio).
    gencode = (V1 / "reward_pb2.py").read_text()
    assert f"# Protobuf Python Version: {stubgen.GENCODE_VERSION}\n" in gencode
    assert "runtime_version" not in gencode
    assert "GRPC_GENERATED_VERSION" not in (V1 / "reward_pb2_grpc.py").read_text()
    assert (stubgen.install_generator() / f"grpcio_tools-{stubgen.GENERATOR_VERSION}.dist-info").is_dir()


def test_the_package_asks_for_the_runtimes_the_stubs_load_on():
    project = tomllib.loads((stubgen.PACKAGE_ROOT / "pyproject.toml").read_text())["project"]
    requirements = {r.name: r for r in map(Requirement, project["dependencies"])}
    assert requirements["protobuf"].specifier == Requirement("protobuf" + stubgen.PROTOBUF_RANGE).specifier
    assert requirements["grpcio"].specifier == Requirement("grpcio" + stubgen.GRPCIO_RANGE).specifier
    # Ranges, not pins: every requirement of the package and its extras.
    for requirement in [*project["dependencies"], *sum(project["optional-dependencies"].values(), [])]:
        assert not re.search(r"==|~=|===", requirement), requirement


def test_stubs_import_against_the_installed_runtime():
    from t2reward.v1 import reward_pb2, reward_pb2_grpc

    frame = reward_pb2.Frame(index=7, decision=True)
    frame.detections.add(label="red cube", box=reward_pb2.BoundingBox(x1=1, y1=2, x2=3, y2=4))
    assert reward_pb2.Frame.FromString(frame.SerializeToString()) == frame
    assert hasattr(reward_pb2_grpc, "RewardServiceStub")
