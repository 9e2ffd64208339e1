"""A client given several server addresses: rendezvous ordering of the replicas, and
episodes kept on the replica that opened them, against real server processes."""

from __future__ import annotations

import contextlib
import re
import signal
import time
import urllib.request
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import t2reward
from t2reward import replicas
from t2reward.errors import ERROR_KIND_KEY
from t2reward.v1 import reward_pb2 as pb
from tools.server_process import ServerProcess, clean_environment, free_port

from .conftest import BINARY, requires_server

ADDRESSES = ["10.0.0.1:50051", "10.0.0.2:50051", "10.0.0.3:50051"]
IMAGE = np.zeros((48, 64, 3), np.uint8)
TASK = "put the red cube in the red bowl"
DETECTIONS = [("red cube", 1, 1, 5, 5), ("red bowl", 10, 10, 30, 30)]


# --- the ordering -------------------------------------------------------------------


def test_the_order_is_the_same_in_every_run_and_for_every_listing_order():
    # Fixed values: a salted hash (Python's hash()) would change them from run to run.
    assert replicas.weight("actor-0", "10.0.0.1:50051") == 12045915096911140889
    expected = {
        "actor-0": ["10.0.0.1:50051", "10.0.0.3:50051", "10.0.0.2:50051"],
        "actor-1": ["10.0.0.3:50051", "10.0.0.2:50051", "10.0.0.1:50051"],
        "actor-3": ["10.0.0.2:50051", "10.0.0.3:50051", "10.0.0.1:50051"],
        "host-a/4242": ["10.0.0.1:50051", "10.0.0.3:50051", "10.0.0.2:50051"],
    }
    for key, order in expected.items():
        assert replicas.rank(key, ADDRESSES) == order
        assert replicas.rank(key, reversed(ADDRESSES)) == order
        assert replicas.rank(key, [*ADDRESSES, ADDRESSES[0]]) == order  # repeats count once


def test_keys_spread_evenly_over_the_replicas():
    addresses = [f"10.0.0.{i}:50051" for i in range(1, 6)]
    firsts = Counter(replicas.rank(f"actor-{i}", addresses)[0] for i in range(3000))
    assert set(firsts) == set(addresses)
    # 600 each on average; blake2b's spread keeps every count within a few percent.
    assert all(500 < count < 700 for count in firsts.values()), firsts


def test_removing_an_address_moves_only_the_keys_that_preferred_it():
    addresses = [f"10.0.0.{i}:50051" for i in range(1, 6)]
    gone = addresses[2]
    left = [a for a in addresses if a != gone]
    moved: Counter[str] = Counter()
    for i in range(2000):
        key = f"actor-{i}"
        before = replicas.rank(key, addresses)
        after = replicas.rank(key, left)
        # Every key's order of the remaining replicas is kept, so a key that did not
        # prefer the removed one keeps its replica, and one that did takes its second.
        assert after == [a for a in before if a != gone]
        if before[0] == gone:
            moved[after[0]] += 1
    assert 300 < sum(moved.values()) < 500  # about a fifth of the keys
    # The lost replica's keys spread over all the others, not onto one neighbour.
    assert set(moved) == set(left) and min(moved.values()) > sum(moved.values()) / 8


def test_adding_an_address_takes_only_the_keys_that_now_prefer_it():
    addresses = [f"10.0.0.{i}:50051" for i in range(1, 5)]
    new = "10.0.0.9:50051"
    changed = 0
    for i in range(2000):
        key = f"actor-{i}"
        before, after = replicas.rank(key, addresses)[0], replicas.rank(key, [*addresses, new])[0]
        if before != after:
            assert after == new
            changed += 1
    assert 300 < changed < 500  # about a fifth


def test_only_an_unreachable_or_draining_replica_sends_an_open_to_the_next():
    def error(cls, kind=None):
        return cls("message", metadata={ERROR_KIND_KEY: kind} if kind else None)

    assert replicas.try_next_replica(error(t2reward.Unavailable))
    assert replicas.try_next_replica(error(t2reward.Unavailable, "draining"))
    assert not replicas.try_next_replica(error(t2reward.Unavailable, "vlm_unavailable"))
    for cls, kind in [
        (t2reward.EpisodeNotFound, "episode_not_found"),
        (t2reward.EpisodeNotFound, None),
        (t2reward.InvalidArgument, "invalid_argument"),
        (t2reward.ResourceExhausted, "too_many_episodes"),
        (t2reward.DeadlineExceeded, None),
        (t2reward.Unauthenticated, None),
        (t2reward.InternalError, None),
    ]:
        assert not replicas.try_next_replica(error(cls, kind)), (cls, kind)


def test_the_client_orders_its_addresses_for_its_key():
    with t2reward.Client("127.0.0.1:1") as one:
        assert one.address == "127.0.0.1:1" and one.addresses == ("127.0.0.1:1",)
    with t2reward.Client(list(reversed(ADDRESSES)), key="actor-1") as several:
        assert several.addresses == ("10.0.0.3:50051", "10.0.0.2:50051", "10.0.0.1:50051")
        assert several.address == "10.0.0.3:50051" and several.key == "actor-1"
    with t2reward.Client(ADDRESSES) as default:
        assert default.key == replicas.default_key()
        assert default.addresses == tuple(replicas.rank(replicas.default_key(), ADDRESSES))
    for bad in ([], [""], ["127.0.0.1:1", 5]):
        with pytest.raises(ValueError):
            t2reward.Client(bad)


# --- against real replicas ----------------------------------------------------------


def start(count: int, stack: contextlib.ExitStack, logs: Path, **options) -> list[ServerProcess]:
    """``count`` servers, each stopped when ``stack`` closes."""
    assert BINARY is not None
    servers = [ServerProcess(BINARY, log=logs / f"replica-{i}.log", **options) for i in range(count)]
    for server in servers:
        stack.callback(server.stop)
    for server in servers:
        server.wait_serving()
    return servers


def start_drainable(count: int, stack: contextlib.ExitStack, logs: Path) -> list[ServerProcess]:
    """``count`` servers whose drain lasts a minute once begun (``drain``): refusing new
    episodes, serving their own. Killed when ``stack`` closes rather than waited for."""
    env = clean_environment({"T2REWARD_SHUTDOWN__GRACE_PERIOD": "60s", "T2REWARD_SHUTDOWN__DRAIN_TIMEOUT": "60s"})
    servers = start(count, stack, logs, env=env)
    stack.callback(lambda: [s.process.kill() for s in servers])
    return servers


def drain(server: ServerProcess) -> None:
    """SIGTERM, then waits until its health says it is draining."""
    server.process.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + 10
    while server.health().returncode == 0:
        assert time.monotonic() < deadline, "the replica did not start draining"
        time.sleep(0.1)


@pytest.fixture(scope="module")
def replica_set(tmp_path_factory) -> Iterator[list[ServerProcess]]:
    """Three replicas shared by the tests that leave them running."""
    if BINARY is None:
        pytest.skip("no t2reward binary")
    with contextlib.ExitStack() as stack:
        yield start(3, stack, tmp_path_factory.mktemp("replicas"))


@pytest.fixture
def fresh_replicas(tmp_path) -> Iterator[list[ServerProcess]]:
    """Three replicas of the test's own, for tests that stop one."""
    if BINARY is None:
        pytest.skip("no t2reward binary")
    with contextlib.ExitStack() as stack:
        yield start(3, stack, tmp_path)


def addresses_of(servers: list[ServerProcess]) -> list[str]:
    return [s.grpc_addr for s in servers]


def key_preferring(address: str, addresses: list[str], prefix: str = "actor", skip: int = 0) -> str:
    """A key whose preferred replica is ``address`` (the ``skip``-th such key)."""
    keys = (f"{prefix}-{i}" for i in range(10_000))
    found = [k for k in keys if replicas.rank(k, addresses)[0] == address]
    return found[skip]


def holders(episode_id: str, addresses: list[str]) -> list[str]:
    """The replicas that hold ``episode_id``, asked one by one; every other one must
    answer NOT_FOUND."""
    found = []
    for address in addresses:
        with t2reward.Client(address, timeout=10.0) as direct:
            try:
                direct.get_episode(episode_id)
            except t2reward.EpisodeNotFound:
                continue
            found.append(address)
    return found


def rpc_counts(server: ServerProcess) -> Counter[tuple[str, str]]:
    """Per (method, status code), the calls the server has answered (its metrics)."""
    text = urllib.request.urlopen(f"http://{server.metrics_addr}/metrics", timeout=10).read().decode()
    counts: Counter[tuple[str, str]] = Counter()
    for line in text.splitlines():
        if line.startswith("t2reward_rpc_duration_seconds_count{"):
            method = re.search(r'method="([^"]+)"', line)
            code = re.search(r'code="([^"]+)"', line)
            assert method and code, line
            counts[method.group(1), code.group(1)] += int(float(line.rsplit(" ", 1)[1]))
    return counts


def calls_of(counts: Counter[tuple[str, str]], method: str) -> int:
    return sum(n for (m, _), n in counts.items() if m == method)


def open_one(client: t2reward.Client, **options) -> t2reward.Episode:
    return client.open_episode(IMAGE, TASK, DETECTIONS, vlm_backend="rules", **options)


def one_frame() -> list:
    """The frames of one step for ``Episode.push``: one frame, the two objects."""
    return [DETECTIONS]


FRAME = pb.Frame(index=1, decision=True)


@requires_server
def test_the_same_key_lands_on_the_same_replica_every_time(replica_set):
    addresses = addresses_of(replica_set)
    key = "actor-7"
    preferred = replicas.rank(key, addresses)[0]
    for listing in (addresses, list(reversed(addresses)), addresses[1:] + addresses[:1]):
        with t2reward.Client(listing, key=key, timeout=10.0) as client:
            assert client.address == preferred
            for _ in range(2):
                episode = open_one(client)
                assert episode.address == preferred
                assert holders(episode.id, addresses) == [preferred]
                episode.close()


@requires_server
def test_several_keys_spread_over_the_replicas(replica_set):
    addresses = addresses_of(replica_set)
    keys = [key_preferring(a, addresses, "spread", skip) for a in addresses for skip in range(2)]
    landed: Counter[str] = Counter()
    for key in keys:
        with t2reward.Client(addresses, key=key, timeout=10.0) as client:
            episode = open_one(client)
            where = holders(episode.id, addresses)
            assert where == [replicas.rank(key, addresses)[0]]
            landed[where[0]] += 1
            episode.close()
    assert landed == Counter({a: 2 for a in addresses})


@requires_server
def test_a_call_for_an_unknown_episode_goes_to_the_preferred_replica_only(replica_set):
    addresses = addresses_of(replica_set)
    with t2reward.Client(addresses, key="actor-unknown", timeout=10.0) as client:
        before = [rpc_counts(s) for s in replica_set]
        with pytest.raises(t2reward.EpisodeNotFound):
            client.get_episode("0" * 32)
        with pytest.raises(t2reward.EpisodeNotFound):
            client.push_frames("0" * 32, [FRAME])
        after = [rpc_counts(s) for s in replica_set]
    for server, was, now in zip(replica_set, before, after):
        expected = 1 if server.grpc_addr == client.address else 0
        assert now["GetEpisode", "NOT_FOUND"] - was["GetEpisode", "NOT_FOUND"] == expected
        assert now["PushFrames", "NOT_FOUND"] - was["PushFrames", "NOT_FOUND"] == expected


@requires_server
def test_an_open_refused_as_invalid_is_not_retried(replica_set):
    addresses = addresses_of(replica_set)
    with t2reward.Client(addresses, key="actor-invalid", timeout=10.0) as client:
        before = [rpc_counts(s) for s in replica_set]
        with pytest.raises(t2reward.InvalidArgument):
            client.open_episode(IMAGE, "", DETECTIONS, vlm_backend="rules")
        with pytest.raises(t2reward.InvalidArgument) as outside_grammar:
            client.open_episode(IMAGE, "juggle the red cube", DETECTIONS, vlm_backend="rules")
        assert outside_grammar.value.kind == "invalid_plan"
        # A failed entry of OpenEpisodes is not retried either.
        results = client.open_episodes([{"image": IMAGE, "task": "", "vlm_backend": "rules"}], return_exceptions=True)
        assert isinstance(results[0], t2reward.InvalidArgument)
        after = [rpc_counts(s) for s in replica_set]
    for server, was, now in zip(replica_set, before, after):
        preferred = server.grpc_addr == client.address
        assert calls_of(now, "OpenEpisode") - calls_of(was, "OpenEpisode") == (2 if preferred else 0)
        assert calls_of(now, "OpenEpisodes") - calls_of(was, "OpenEpisodes") == (1 if preferred else 0)


@requires_server
def test_after_a_replica_stops_new_episodes_open_on_the_next_and_stay_there(fresh_replicas):
    addresses = addresses_of(fresh_replicas)
    first = fresh_replicas[0]
    key = key_preferring(first.grpc_addr, addresses)
    order = replicas.rank(key, addresses)
    second = next(s for s in fresh_replicas if s.grpc_addr == order[1])
    third = next(s for s in fresh_replicas if s.grpc_addr == order[2])
    with t2reward.Client(addresses, key=key, timeout=10.0) as client:
        lost = open_one(client)
        assert lost.address == first.grpc_addr
        first.stop()

        # An episode of the stopped replica fails there and is not looked for elsewhere.
        before = [rpc_counts(second), rpc_counts(third)]
        for call in (
            lost.get,
            lambda: lost.push(one_frame()),
            lambda: client.get_episode(lost.id),
            lambda: client.push_frames(lost.id, [FRAME]),
            lambda: client.close_episode(lost.id),
        ):
            with pytest.raises(t2reward.Unavailable) as caught:
                call()
            assert caught.value.kind is None  # no t2reward server answered
        assert [rpc_counts(second), rpc_counts(third)] == before

        # A new episode for the key opens on its second choice, and stays there.
        episode = open_one(client)
        assert episode.address == second.grpc_addr
        assert holders(episode.id, [second.grpc_addr, third.grpc_addr]) == [second.grpc_addr]
        before = [rpc_counts(second), rpc_counts(third)]
        update = episode.push(one_frame()).updates[0]
        assert episode.get().counters.decisions == 1
        # The client's own calls by id go there too, not to the preferred replica.
        assert client.get_episode(episode.id).counters.last_frame_index == update.frame_index
        client.push_frames(episode.id, episode.make_frames(one_frame()))
        stream = episode.stream()
        stream.send_step(one_frame())
        assert stream.next_update(timeout=10.0).decision == 3
        summary = episode.close()
        assert summary.decisions == 3
        now = [rpc_counts(second), rpc_counts(third)]
        assert now[1] == before[1]  # the third replica saw none of it
        assert now[0]["PushFrames", "OK"] - before[0]["PushFrames", "OK"] == 2
        assert now[0]["GetEpisode", "OK"] - before[0]["GetEpisode", "OK"] == 2
        assert now[0]["CloseEpisode", "OK"] - before[0]["CloseEpisode", "OK"] == 1

        # OpenEpisodes moves on the same way, and a StepBatch stream opened after it
        # goes where its episodes are.
        entry = {"image": IMAGE, "task": TASK, "detections": DETECTIONS, "vlm_backend": "rules"}
        batch = client.open_episodes([entry, entry])
        assert {e.address for e in batch} == {second.grpc_addr}
        with client.step_batch() as steps:
            results = steps.step([(e.id, e.make_frames(one_frame())[0]) for e in batch])
        assert all(r.ok and r.update is not None for r in results)
        for e in batch:
            e.close()


@requires_server
def test_a_draining_replica_sends_new_episodes_on_and_keeps_its_own(tmp_path):
    with contextlib.ExitStack() as stack:
        servers = start_drainable(2, stack, tmp_path)
        addresses = addresses_of(servers)
        key = key_preferring(servers[0].grpc_addr, addresses)
        with t2reward.Client(addresses, key=key, timeout=10.0) as client:
            kept = open_one(client)
            drain(servers[0])

            episode = open_one(client)
            assert episode.address == servers[1].grpc_addr
            assert holders(episode.id, addresses) == [servers[1].grpc_addr]
            # The draining replica, still up, would answer NOT_FOUND for it: every
            # call must reach the second.
            episode.push(one_frame())
            assert client.get_episode(episode.id).counters.decisions == 1
            assert client.close_episode(episode.id).decisions == 1
            # Closed, the id is forgotten by the client, which asks the preferred
            # replica; the Episode keeps to its own, which knows it was closed.
            with pytest.raises(t2reward.EpisodeNotFound) as unknown:
                client.get_episode(episode.id)
            assert unknown.value.kind == "episode_not_found"
            with pytest.raises(t2reward.EpisodeNotFound) as closed:
                episode.get()
            assert closed.value.kind == "episode_closed"
            # The draining replica's own episode carries on there.
            kept.push(one_frame())
            assert kept.get().counters.decisions == 1
            assert kept.address == servers[0].grpc_addr
            counts = rpc_counts(servers[0])
            assert counts["OpenEpisode", "UNAVAILABLE"] == 1 and counts["OpenEpisode", "OK"] == 1


@requires_server
def test_an_unavailable_vlm_is_not_a_reason_to_try_the_next_replica(tmp_path):
    env = clean_environment({"T2REWARD_VLM__RETRIES": "0"})
    no_vlm = ("serve", "--vlm", "openai", "--vlm-url", f"http://127.0.0.1:{free_port()}/v1", "--vlm-model", "m")
    with contextlib.ExitStack() as stack:
        servers = start(2, stack, tmp_path, args=no_vlm, env=env)
        addresses = addresses_of(servers)
        key = key_preferring(servers[0].grpc_addr, addresses)
        with t2reward.Client(addresses, key=key, timeout=10.0) as client:
            with pytest.raises(t2reward.Unavailable) as caught:
                client.open_episode(IMAGE, TASK, DETECTIONS)
            assert caught.value.kind == "vlm_unavailable"
        assert calls_of(rpc_counts(servers[0]), "OpenEpisode") == 1
        assert calls_of(rpc_counts(servers[1]), "OpenEpisode") == 0


def test_every_replica_unreachable_raises_unavailable():
    addresses = [f"127.0.0.1:{free_port()}" for _ in range(3)]
    with t2reward.Client(addresses, timeout=5.0) as client:
        with pytest.raises(t2reward.Unavailable):
            open_one(client)
        with pytest.raises(t2reward.Unavailable):
            client.wait_for_ready(timeout=0.2)


@requires_server
def test_a_vector_steps_episodes_on_a_draining_replica_and_on_the_next_together(tmp_path):
    from t2reward.vector import EpisodeVector

    with contextlib.ExitStack() as stack:
        servers = start_drainable(2, stack, tmp_path)
        addresses = addresses_of(servers)
        key = key_preferring(servers[0].grpc_addr, addresses)
        vector = EpisodeVector(2, addresses, key=key, vlm_backend="rules")
        stack.callback(vector.close)
        vector.open([0, 1], [IMAGE, IMAGE], [TASK, TASK], [DETECTIONS, DETECTIONS])
        assert [e.address for e in vector.episodes if e] == [servers[0].grpc_addr] * 2
        outcomes = vector.step([one_frame(), one_frame()])
        assert [o.error for o in outcomes if o] == [None, None] and vector.messages_sent == 1

        drain(servers[0])
        # Sub-env 1's episode ends and its next one opens on the second replica, while
        # sub-env 0's carries on on the draining one.
        vector.finish([1])
        vector.open([1], [IMAGE], [TASK], [DETECTIONS])
        kept, moved = vector.episodes
        assert kept is not None and moved is not None
        assert holders(kept.id, addresses) == [servers[0].grpc_addr]
        assert holders(moved.id, addresses) == [servers[1].grpc_addr]

        outcomes = vector.step([one_frame(), one_frame()])
        assert [o.error for o in outcomes if o] == [None, None]
        # One message to each replica: an entry sent to the other would be NOT_FOUND.
        assert vector.messages_sent == 3
        assert kept.get().counters.decisions == 2 and moved.get().counters.decisions == 1
