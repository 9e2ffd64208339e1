"""The numpy peer serves the API subset the load generator uses: OpenEpisode(s) with a
given plan, a reward for every decision frame of a stream, StepBatch stepping many
episodes per message with the rewards a stream of each would get and entries failing on
their own, the summary at close; and refuses what it does not do. The batch path's
vectorised affordance gives the scalar one's distances. The filter bench runs and
reports every case."""

from __future__ import annotations

import json
import subprocess
import sys

import bench_repo
import grpc
import numpy as np
import pytest
from cube_in_bowl_episode import FRAMES, detection, frames, open_request

from bench.peer.inside_affordance import InsideAffordance, inside_distances
from bench.peer.peer_server import PeerEpisode, PeerRewardService
from t2reward.v1 import reward_pb2 as pb
from t2reward.v1 import reward_pb2_grpc as pb_grpc


@pytest.fixture(scope="module")
def stub(tmp_path_factory):
    peer = bench_repo.start_peer(tmp_path_factory.mktemp("peer") / "peer.log")
    with grpc.insecure_channel(peer.address) as channel:
        yield pb_grpc.RewardServiceStub(channel)
    peer.stop()


def stream(episode_id, frame_list):
    for i, frame in enumerate(frame_list):
        yield pb.StreamFramesRequest(episode_id=episode_id if i == 0 else "", frame=frame)


def test_a_stream_gets_one_reward_per_decision_frame_and_close_counts_every_frame(stub):
    opened = stub.OpenEpisode(open_request(seed=3), timeout=30)
    assert len(opened.episode_id) == 32
    assert [s.target for s in opened.plan.subgoals] == ["red cube", "blue cube"]
    assert opened.filter.seed == 3 and opened.filter.particles == 100
    sent = frames()
    for frame in sent:
        frame.decision = frame.index % 5 == 0
    updates = list(stub.StreamFrames(stream(opened.episode_id, sent), timeout=30))
    assert [u.frame_index for u in updates] == list(range(5, FRAMES + 1, 5))
    assert [u.decision for u in updates] == list(range(1, len(updates) + 1))
    assert all(len(u.h_hat) == 2 and all(0.0 <= h <= 1.0 for h in u.h_hat) for u in updates)
    # In the bowl by frame 40, out again by frame 70; the blue cube stays out.
    by_frame = {u.frame_index: u for u in updates}
    assert by_frame[40].h_hat[0] > 0.5 > by_frame[70].h_hat[0]
    assert by_frame[40].h_hat[1] < 0.5
    summary = stub.CloseEpisode(pb.CloseEpisodeRequest(episode_id=opened.episode_id), timeout=30).summary
    assert (summary.frames, summary.decisions) == (FRAMES, len(updates))
    assert summary.total_reward == pytest.approx(sum(u.reward for u in updates))
    # Ten frames without the red cube.
    assert summary.counters.unobserved == 10


def test_what_the_peer_does_not_do_is_refused(stub):
    request = open_request(seed=1)
    request.plan.affordances[0] = "def satisfied(boxes):\n    return workspace()\n"
    with pytest.raises(grpc.RpcError) as refused:
        stub.OpenEpisode(request, timeout=30)
    assert refused.value.code() == grpc.StatusCode.INVALID_ARGUMENT

    with pytest.raises(grpc.RpcError) as unknown:
        list(stub.StreamFrames(stream("0" * 32, frames()[:1]), timeout=30))
    assert unknown.value.code() == grpc.StatusCode.NOT_FOUND

    episode = stub.OpenEpisode(open_request(seed=1), timeout=30).episode_id
    backwards = [frames()[4], frames()[2]]
    with pytest.raises(grpc.RpcError) as older:
        list(stub.StreamFrames(stream(episode, backwards), timeout=30))
    assert older.value.code() == grpc.StatusCode.INVALID_ARGUMENT


OBJECTS = ["red cube", "blue cube", "red bowl", "blue bowl"]


def by_index(frame: pb.Frame) -> pb.Frame:
    """``frame`` with every detection naming its object by its index in the plan."""
    out = pb.Frame()
    out.CopyFrom(frame)
    for d in out.detections:
        d.label_index = OBJECTS.index(d.label)
        d.label = ""
    return out


def entry(episode_id, frame=None):
    return pb.EpisodeFrame(episode_id=episode_id, frame=frame)


def step(stub, batches):
    return list(stub.StepBatch(iter([pb.StepBatchRequest(frames=b) for b in batches]), timeout=30))


def test_a_batch_earns_what_a_stream_of_each_episode_earns(stub):
    seeds = [11, 12, 13]
    opened = stub.OpenEpisodes(pb.OpenEpisodesRequest(episodes=[open_request(seed=s) for s in seeds]), timeout=30)
    ids = [r.episode.episode_id for r in opened.results]
    assert all(len(i) == 32 for i in ids) and [r.episode.filter.seed for r in opened.results] == seeds
    sent = frames()
    for frame in sent:
        frame.decision = frame.index % 3 == 0
    # Episode 0 by label, 1 by label_index, 2 by label_index with an unknown label and a
    # weaker duplicate of the red bowl in every frame.
    batches = []
    for frame in sent:
        noisy = by_index(frame)
        noisy.detections.append(detection("green cube", (1.0, 1.0, 5.0, 5.0)))
        noisy.detections.append(detection("red bowl", (400.0, 10.0, 500.0, 90.0)))
        noisy.detections[-1].score = 0.1
        batches.append([entry(ids[0], frame), entry(ids[1], by_index(frame)), entry(ids[2], noisy)])
    replies = step(stub, batches)
    assert len(replies) == FRAMES
    for i, seed in enumerate(seeds):
        reference = stub.OpenEpisode(open_request(seed=seed), timeout=30).episode_id
        expected = list(stub.StreamFrames(stream(reference, sent), timeout=30))
        results = [reply.results[i] for reply in replies]
        assert all(r.episode_id == ids[i] and not r.HasField("error") for r in results)
        got = [r.update for r in results if r.HasField("update")]
        assert [u.frame_index for u in got] == [u.frame_index for u in expected] == list(range(3, FRAMES + 1, 3))
        for u, e in zip(got, expected):
            assert u.decision == e.decision and u.done == e.done
            assert list(u.h_hat) == pytest.approx(list(e.h_hat), abs=1e-12)
            assert u.reward == pytest.approx(e.reward, abs=1e-12)
        summary = stub.CloseEpisode(pb.CloseEpisodeRequest(episode_id=ids[i]), timeout=30).summary
        assert (summary.frames, summary.counters.unobserved) == (FRAMES, 10)
        assert (summary.counters.unknown_labels, summary.counters.duplicate_labels) == (
            (FRAMES, FRAMES) if i == 2 else (0, 0)
        )


def test_batch_entries_fail_on_their_own_and_leave_their_episode_as_it_was(stub):
    a, b, closed = (stub.OpenEpisode(open_request(seed=s), timeout=30).episode_id for s in (1, 2, 3))
    stub.CloseEpisode(pb.CloseEpisodeRequest(episode_id=closed), timeout=30)
    sent = frames()
    nan = pb.Frame()
    nan.CopyFrom(sent[0])
    nan.detections[1].box.y1 = float("nan")
    beyond = by_index(sent[0])
    beyond.detections[2].label_index = 4
    both = by_index(sent[0])
    both.detections[0].label = "red bowl"
    first = [
        entry(a, sent[0]),
        entry("0" * 32, sent[0]),
        entry(b, nan),
        entry(closed, sent[0]),
        entry(b, beyond),
        entry(b, both),
        entry(b),
        # Entries of one episode apply in order: frame 1, then frame 1 again.
        entry(b, sent[0]),
        entry(b, sent[0]),
        entry("not an id", sent[0]),
    ]
    (reply, second) = step(stub, [first, [entry(a, sent[1]), entry(b, sent[1])]])
    errors = [(r.error.code, r.error.kind, r.error.message) if r.HasField("error") else None for r in reply.results]
    assert [r.episode_id for r in reply.results] == [e.episode_id for e in first]
    assert errors[0] is None and errors[7] is None
    assert reply.results[0].update.frame_index == reply.results[7].update.frame_index == 1
    expected = {
        1: (5, "episode_not_found", "not found"),
        2: (3, "invalid_frame", "frame 1: detections[1].box"),
        3: (5, "episode_closed", "closed"),
        4: (3, "invalid_frame", "detections[2].label_index: is 4"),
        5: (3, "invalid_frame", "detections[0].label_index: is set together with label"),
        6: (3, "invalid_argument", "frame"),
        8: (3, "invalid_frame", "index"),
        9: (3, "invalid_argument", "episode_id"),
    }
    for i, (code, kind, says) in expected.items():
        assert errors[i][:2] == (code, kind), (i, errors[i])
        assert says in errors[i][2], (i, errors[i])
    assert all(not r.HasField("error") for r in second.results)
    # The failed entries left b as it was: it saw frames 1 and 2 only.
    summary = stub.CloseEpisode(pb.CloseEpisodeRequest(episode_id=b), timeout=30).summary
    assert (summary.frames, summary.counters.last_frame_index) == (2, 2)


def test_in_a_batch_the_higher_score_wins_and_the_first_on_a_tie_as_alone():
    service = PeerRewardService()
    ids = [service._open(open_request(seed=s)).episode_id for s in (4, 5)]
    alone = [PeerEpisode(open_request(seed=s)) for s in (4, 5)]
    for frame in frames():
        # A stronger red bowl after the real one (it wins), and a blue bowl as strong as
        # the real one after it (the real one stays).
        doubled = pb.Frame()
        doubled.CopyFrom(frame)
        doubled.detections.append(detection("red bowl", (130.0, 100.0, 230.0, 180.0)))
        doubled.detections[-1].score = 0.95
        doubled.detections.append(detection("blue bowl", (0.0, 0.0, 100.0, 80.0)))
        reply = service.step_batch(
            pb.StepBatchRequest(frames=[entry(ids[0], doubled), entry(ids[1], by_index(doubled))])
        )
        for result, episode in zip(reply.results, alone):
            assert result.update == episode.apply(doubled), frame.index
    for episode_id, episode in zip(ids, alone):
        batched = service.episodes[episode_id].summary().counters
        assert batched == episode.summary().counters
        assert batched.duplicate_labels == 2 * FRAMES


def test_open_episodes_fails_only_the_bad_entry(stub):
    bad = open_request(seed=1)
    bad.plan.affordances[1] = "def satisfied(boxes):\n    return workspace()\n"
    results = stub.OpenEpisodes(pb.OpenEpisodesRequest(episodes=[open_request(seed=1), bad]), timeout=30).results
    assert results[0].HasField("episode") and not results[0].HasField("error")
    assert results[1].error.code == 3 and "plan.affordances[1]" in results[1].error.message
    stub.CloseEpisode(pb.CloseEpisodeRequest(episode_id=results[0].episode.episode_id), timeout=30)


def test_the_vectorised_affordance_gives_the_scalar_distances():
    rng = np.random.default_rng(7)
    width, height = 640.0, 480.0
    affordance = InsideAffordance(width, height)
    m = 3000
    # Float32 boxes, as they come over the wire: targets anywhere, references from
    # needle-thin to far larger than the image, some covering it whole.
    targets = rng.uniform(-200.0, 900.0, (m, 4))
    targets[:, 2:] = targets[:, :2] + rng.uniform(1e-3, 300.0, (m, 2))
    references = rng.uniform(-400.0, 900.0, (m, 4))
    references[:, 2:] = references[:, :2] + rng.choice([1e-4, 1.0, 50.0, 300.0, 2000.0], (m, 2))
    references[:20] = (-1000.0, -1000.0, 2000.0, 2000.0)
    targets, references = (a.astype(np.float32).astype(np.float64) for a in (targets, references))
    d0, d1, valid = inside_distances(targets, references, width, height, 1.0 / affordance.diagonal)
    for i in range(m):
        scalar = affordance.distances(tuple(targets[i].tolist()), tuple(references[i].tolist()))
        if scalar is None:
            assert not valid[i], i
        else:
            assert valid[i] and scalar == (d0[i], d1[i]), (i, scalar, d0[i], d1[i])
    assert not valid[:20].any() and valid[20:].sum() > m // 2


def test_the_filter_bench_reports_every_case():
    run = subprocess.run(
        [sys.executable, "-m", "bench.peer.bench_filter", "--updates", "5", "--repeat", "2", "--warmup", "1", "--json"],
        cwd=bench_repo.REPO, capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    cases = [json.loads(line) for line in run.stdout.splitlines()]
    assert [(c["particles"], c["subgoals"]) for c in cases] == [(k, n) for k in (100, 1000) for n in (1, 4, 8)]
    for case in cases:
        assert case["updates"] == 10
        assert 0 < case["fastest_batch_us"] <= case["mean_us"] <= case["slowest_batch_us"]
