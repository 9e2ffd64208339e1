"""Which replica of the t2reward service a client prefers, by rendezvous hashing.

An episode lives in the memory of the replica that opened it, so a client given several
server addresses opens each episode on one replica and keeps every later call for it
there. ``rank`` orders the addresses for a key: each (key, address) pair gets a weight
from blake2b, and the addresses are sorted by descending weight. The first is the
key's preferred replica, the others the order to fall back in.

Rendezvous (highest-random-weight) hashing, because:

- a key prefers the same replica in every process and every run, whatever order the
  addresses are listed in (blake2b is not salted per process, as ``hash()`` is);
- removing an address moves only the keys that preferred it, each to its own next
  choice, and adding one takes only the keys that now prefer it: every other actor
  keeps its replica, and with it its episodes and the replica's setup cache;
- keys spread evenly over the replicas, and so do the keys of a lost replica (not all
  onto one neighbour, as on a ring without virtual nodes);
- it needs no ring or table: a client has a few addresses and hashes each once.

Addresses are hashed as written: clients that should agree must spell them alike
(``10.0.0.5:50051`` and ``pod-a:50051`` are different replicas to the hash).
"""

from __future__ import annotations

import hashlib
import os
import socket
from collections.abc import Iterable

import grpc

from .errors import T2RewardError


def default_key() -> str:
    """``<hostname>/<pid>``: stable for the life of a process, and different for the
    processes of one machine, so they spread over the replicas. Pass the ``Client``
    a ``key`` (an actor's id, say) to keep to one replica across restarts."""
    return f"{socket.gethostname()}/{os.getpid()}"


def weight(key: str, address: str) -> int:
    """The pair's weight: the 8-byte blake2b digest of the key's length, the key
    and the address (the length keeps ("ab", "c") and ("a", "bc") apart)."""
    key_bytes = key.encode()
    digest = hashlib.blake2b(len(key_bytes).to_bytes(8, "big") + key_bytes + address.encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big")


def rank(key: str, addresses: Iterable[str]) -> list[str]:
    """The distinct ``addresses``, the replica ``key`` prefers first, then the order to
    fall back in. Ties of weight (2**-64 per pair) go to the greater address."""
    return sorted(dict.fromkeys(addresses), key=lambda address: (weight(key, address), address), reverse=True)


def try_next_replica(error: T2RewardError) -> bool:
    """Whether an OpenEpisode or OpenEpisodes that failed with ``error`` goes on to the
    next replica: only when the replica could not be reached (UNAVAILABLE without a
    t2reward kind: no connection, a proxy with no backend) or refuses new episodes
    (``draining``). ``vlm_unavailable`` stays: the setup already retried the VLM, which
    the replicas usually share. Any other failure (NOT_FOUND, INVALID_ARGUMENT, a
    deadline, ...) would fail the same way elsewhere, or may have opened the episode."""
    return error.code == grpc.StatusCode.UNAVAILABLE and error.kind in (None, "draining")
