"""The client's transport behaviour, against an in-process RewardService."""

import io
import socket
import threading
import time
from pathlib import Path

import grpc
import numpy as np
import pytest
from PIL import Image

import t2reward
from t2reward import convert
from t2reward.v1 import reward_pb2 as pb

from .recording_service import SLOW_EPISODE, RecordingRewardService, start

TLS = Path(__file__).parent / "fixtures" / "tls"
PLAN = {
    "objects": ["red cube", "red bowl"],
    "subgoals": [{"text": "The red cube is inside the red bowl.", "target": "red cube", "references": ["red bowl"]}],
}


@pytest.fixture
def service():
    return RecordingRewardService(token="s3cret")


@pytest.fixture
def address(service):
    server, address = start(service)
    yield address
    server.stop(grace=None)


@pytest.fixture
def client(address):
    with t2reward.Client(address, token="s3cret", timeout=5.0) as client:
        yield client


def image():
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, size=(48, 64, 3), dtype=np.uint8)


def test_open_episode_sends_the_image_as_png_the_detections_and_the_settings(client, service):
    picture = image()
    episode = client.open_episode(
        picture,
        "Place the red cube in the red bowl",
        [("red cube", 1, 2, 10, 12), {"label": "red bowl", "x1": 20, "y1": 5, "x2": 40, "y2": 30, "score": 0.5}],
        plan=PLAN,
        labels={"env": "test"},
        vlm_backend="rules",
        particles=50,
        reward_mode="abs",
        subgoal_weights=[1.0],
        seed=7,
    )
    request = service.open_requests[0]
    decoded = np.asarray(Image.open(io.BytesIO(request.image)))
    assert np.array_equal(decoded, picture)
    assert [d.label for d in request.initial_detections] == ["red cube", "red bowl"]
    assert request.initial_detections[1].box == pb.BoundingBox(x1=20, y1=5, x2=40, y2=30)
    assert request.initial_detections[1].score == pytest.approx(0.5)
    assert request.filter.particles == 50 and request.filter.seed == 7
    assert request.filter.reward_mode == pb.REWARD_MODE_ABS
    assert list(request.filter.subgoal_weights) == [1.0]
    assert not request.filter.HasField("alpha")  # unset options keep the server's default
    assert request.vlm_backend == "rules" and dict(request.labels) == {"env": "test"}
    assert service.metadata[0]["authorization"] == "Bearer s3cret"
    assert episode.id == f"{1:032x}"
    assert episode.subgoals == ["The red cube is inside the red bowl."]


def test_encoded_images_pass_through_and_bad_images_are_refused():
    png = convert.encode_image(image())
    assert convert.encode_image(png) == png
    assert convert.image_size(png) == (64, 48)
    with pytest.raises(ValueError):
        convert.encode_image(b"GIF89a...")
    with pytest.raises(ValueError):
        convert.encode_image(np.zeros((4, 4, 3), dtype=np.float32))
    with pytest.raises(ValueError):
        convert.encode_image(np.zeros((4, 4, 2), dtype=np.uint8))


def test_enum_settings_take_short_names_or_numbers():
    settings = convert.filter_settings(reward_mode="SIGNED", epsilon=None)
    assert settings.reward_mode == pb.REWARD_MODE_SIGNED
    assert not settings.HasField("epsilon")
    assert convert.filter_settings(reward_mode="reward_mode_abs").reward_mode == pb.REWARD_MODE_ABS
    assert convert.filter_settings(reward_mode=pb.REWARD_MODE_ABS).reward_mode == pb.REWARD_MODE_ABS
    with pytest.raises(ValueError, match="signed"):
        convert.filter_settings(reward_mode="absolute")


def test_unknown_options_fail_before_any_call(client, service):
    with pytest.raises(TypeError, match="particle"):
        client.open_episode(image(), "task", particle=10)
    with pytest.raises(TypeError, match="goals"):
        client.open_episode(image(), "task", plan={"goals": []})
    assert service.calls == []


def test_unknown_episode_is_episode_not_found(client):
    with pytest.raises(t2reward.EpisodeNotFound) as caught:
        client.get_episode("0" * 32)
    error = caught.value
    assert isinstance(error, t2reward.T2RewardError)
    assert error.code == grpc.StatusCode.NOT_FOUND
    assert "not found" in error.message


class FailedCall(grpc.RpcError, grpc.Call):
    """A failed call as grpcio raises it, with the trailing metadata a server sent."""

    def __init__(self, code, details, trailing):
        self._code, self._details, self._trailing = code, details, trailing

    def code(self):
        return self._code

    def details(self):
        return self._details

    def trailing_metadata(self):
        return self._trailing

    def initial_metadata(self):
        return ()

    def is_active(self):
        return False

    def time_remaining(self):
        return None

    def cancel(self):
        return False

    def add_callback(self, callback):
        return False


def test_the_servers_error_kind_is_read_from_the_trailing_metadata():
    trailing = (("t2reward-error", "episode_closed"),)
    closed = FailedCall(grpc.StatusCode.NOT_FOUND, "episode 00 not found: it was closed 3s ago", trailing)
    error = t2reward.errors.from_rpc_error(closed)
    assert isinstance(error, t2reward.EpisodeNotFound)
    assert error.kind == "episode_closed"
    assert error.metadata == {"t2reward-error": "episode_closed"}
    # A status that did not come from the service (a proxy, the client's own deadline)
    # has no kind.
    proxy = t2reward.errors.from_rpc_error(FailedCall(grpc.StatusCode.UNAVAILABLE, "upstream connect error", ()))
    assert isinstance(proxy, t2reward.Unavailable)
    assert proxy.kind is None


def test_invalid_request_is_invalid_argument(client):
    with pytest.raises(t2reward.InvalidArgument) as caught:
        client.open_episode(image(), "")
    assert caught.value.code == grpc.StatusCode.INVALID_ARGUMENT


def test_missing_token_is_unauthenticated(address):
    with t2reward.Client(address, timeout=5.0) as anonymous, pytest.raises(t2reward.Unauthenticated):
        anonymous.open_episode(image(), "task")


def test_a_call_past_its_deadline_is_deadline_exceeded(client, service):
    service.frames[SLOW_EPISODE] = []
    started = time.monotonic()
    with pytest.raises(t2reward.DeadlineExceeded):
        client.get_episode(SLOW_EPISODE, timeout=0.2)
    assert time.monotonic() - started < 1.5  # did not wait for the 2 s answer


def test_setup_calls_wait_for_the_vlm_longer_than_other_calls(address, service):
    with t2reward.Client(address, token="s3cret", timeout=5.0, setup_timeout=120.0) as client:
        episode = client.open_episode(image(), "Put the red cube in the red bowl", plan=PLAN)
        client.get_episode(episode.id)
        # (The deadline travels rounded, so a little over its value may arrive.)
        assert 60.0 < service.time_remaining["OpenEpisode"] <= 121.0
        assert service.time_remaining["GetEpisode"] <= 6.0
        # A call's own timeout wins over both.
        client.get_episode(episode.id, timeout=30.0)
        assert 6.0 < service.time_remaining["GetEpisode"] <= 31.0
    # By default a setup may take as long as the server's own bound on one.
    assert t2reward.Client(address).setup_timeout == 300.0


def test_no_server_is_unavailable():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with t2reward.Client(f"127.0.0.1:{port}", timeout=2.0) as client:
        with pytest.raises(t2reward.Unavailable):
            client.get_episode("0" * 32)
        with pytest.raises(t2reward.Unavailable):
            client.wait_for_ready(timeout=0.2)


def test_stream_returns_the_update_of_each_decision_frame_in_order(client, service):
    episode = client.open_episode(image(), "task", plan=PLAN)
    stream = episode.stream()
    decisions = []
    for step in range(5):
        frames = [[("red cube", 1, 1, 5, 5)]] * 3 + [[("red cube", 1, 1, 5, 5)] * (step + 1)]
        decisions.append(stream.send_step(frames))
    updates = [stream.update_for(index, timeout=5.0) for index in decisions]
    assert [u.frame_index for u in updates] == decisions == [4, 8, 12, 16, 20]
    assert [u.decision for u in updates] == [1, 2, 3, 4, 5]
    assert [u.reward for u in updates] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert episode.stream() is stream  # one stream per episode
    summary = episode.close()
    assert summary.frames == 20
    assert service.closed == [episode.id]


def test_sending_does_not_wait_for_the_server(client, service):
    episode = client.open_episode(image(), "task", plan=PLAN)
    service.stream_gate.clear()  # the server will not read frames yet
    stream = episode.stream()
    sent = []

    def send_all():
        for _ in range(200):
            sent.append(stream.send([("red cube", 1, 1, 5, 5)], decision=True))

    sender = threading.Thread(target=send_all, daemon=True)
    sender.start()
    sender.join(timeout=5.0)
    assert not sender.is_alive() and len(sent) == 200
    last = sent[-1]
    with pytest.raises(t2reward.DeadlineExceeded):
        stream.next_update(timeout=0.1)
    service.stream_gate.set()
    assert stream.update_for(last, timeout=5.0).frame_index == last
    assert len(stream.close()) == 0
    episode.close()


def test_a_rejected_frame_ends_the_stream_and_a_new_one_goes_on(client):
    episode = client.open_episode(image(), "task", plan=PLAN)
    stream = episode.stream()
    first = stream.send([("red cube", 1, 1, 5, 5)], decision=True)
    assert stream.update_for(first, timeout=5.0).frame_index == first
    stream.send([("red cube", 1, 1, 5, 5)], decision=True, index=first)  # repeated index
    with pytest.raises(t2reward.InvalidArgument, match="index"):
        stream.next_update(timeout=5.0)
    with pytest.raises(t2reward.InvalidArgument):
        stream.send([("red cube", 1, 1, 5, 5)])
    again = episode.stream()
    assert again is not stream
    index = again.send([("red cube", 1, 1, 5, 5)], decision=True)
    assert again.update_for(index, timeout=5.0).frame_index == index > first
    episode.close()


def test_an_unread_stream_error_is_raised_on_close(client):
    episode = client.open_episode(image(), "task", plan=PLAN)
    stream = episode.stream()
    stream.send([("red cube", 5, 1, 1, 5)], decision=True)  # x1 > x2
    with pytest.raises(t2reward.InvalidArgument, match="bad box"):
        stream.close()
    episode.close()


def test_push_shares_frame_indices_with_the_stream(client, service):
    episode = client.open_episode(image(), "task", plan=PLAN)
    response = episode.push([[("red cube", 1, 1, 5, 5)], [("red cube", 1, 1, 5, 5)]])
    assert [u.frame_index for u in response.updates] == [2]
    index = episode.stream().send([], decision=True)
    assert index == 3
    assert episode.stream().update_for(index, timeout=5.0).frame_index == 3
    assert episode.get().counters.frames == 3
    episode.close()


def test_closing_twice_makes_one_call_and_closed_episodes_are_not_found(client, service):
    with client.open_episode(image(), "task", plan=PLAN) as episode:
        pass
    assert episode.closed
    first = episode.close()
    assert episode.close() is first
    assert service.calls.count("CloseEpisode") == 1
    with pytest.raises(t2reward.EpisodeNotFound):
        client.close_episode(episode.id)


def test_tls_with_a_root_certificate_and_token():
    service = RecordingRewardService(token="t")
    credentials = grpc.ssl_server_credentials([((TLS / "server.key").read_bytes(), (TLS / "server.crt").read_bytes())])
    server, address = start(service, credentials)
    try:
        with t2reward.Client(
            address, token="t", root_certificates=TLS / "server.crt", tls_server_name="localhost", timeout=5.0
        ) as client:
            episode = client.open_episode(image(), "task", plan=PLAN)
            assert episode.id
        with t2reward.Client(address, token="t", timeout=2.0) as plaintext, pytest.raises(t2reward.Unavailable):
            plaintext.open_episode(image(), "task", plan=PLAN)
    finally:
        server.stop(grace=None)


def test_a_cancelled_stream_takes_no_more_frames(client):
    episode = client.open_episode(image(), "task", plan=PLAN)
    stream = episode.stream()
    stream.cancel()
    with pytest.raises(t2reward.T2RewardError):
        stream.send([("red cube", 1, 1, 5, 5)])
    assert stream.close() == []
    episode.close()
