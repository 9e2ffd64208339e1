"""An in-process RewardService that records what clients send, for testing the
client's transport behaviour (metadata, deadlines, streaming, status mapping) without
the Rust server. It implements the proto's validation rules that the client relies
on, and nothing of the filter: rewards here are placeholders, not the paper's."""

from __future__ import annotations

import threading
import time
from concurrent import futures

import grpc

from t2reward.v1 import reward_pb2 as pb
from t2reward.v1 import reward_pb2_grpc

SLOW_EPISODE = "5" * 32
"""GetEpisode on this id sleeps, to exercise deadlines."""


class RecordingRewardService(reward_pb2_grpc.RewardServiceServicer):
    def __init__(self, token: str | None = None):
        self.token = token
        self.metadata: list[dict[str, str]] = []
        self.open_requests: list[pb.OpenEpisodeRequest] = []
        self.frames: dict[str, list[pb.Frame]] = {}
        self.closed: list[str] = []
        self.closed_frames: dict[str, int] = {}
        self.calls: list[str] = []
        self.time_remaining: dict[str, float | None] = {}
        """Per method, the seconds its last call had left when it arrived."""
        self.stream_gate = threading.Event()
        self.stream_gate.set()
        self._last_index: dict[str, int] = {}
        self._lock = threading.Lock()

    def _check(self, method: str, context: grpc.ServicerContext) -> None:
        metadata = dict(context.invocation_metadata())
        with self._lock:
            self.calls.append(method)
            self.metadata.append(metadata)
            self.time_remaining[method] = context.time_remaining()
        if self.token is not None and metadata.get("authorization") != f"Bearer {self.token}":
            context.abort(grpc.StatusCode.UNAUTHENTICATED, "missing or wrong bearer token")

    def _episode(self, episode_id: str, context: grpc.ServicerContext) -> list[pb.Frame]:
        if episode_id not in self.frames:
            context.abort(grpc.StatusCode.NOT_FOUND, f"episode {episode_id} not found")
        return self.frames[episode_id]

    def _apply(self, episode_id: str, frame: pb.Frame, context: grpc.ServicerContext) -> pb.RewardUpdate | None:
        frames = self._episode(episode_id, context)
        last = self._last_index.get(episode_id, -1)
        if frame.index <= last:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, f"frame index {frame.index} after {last}")
        for d in frame.detections:
            if not d.box.x1 < d.box.x2 or not d.box.y1 < d.box.y2:
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, f"bad box for {d.label!r}")
        self._last_index[episode_id] = frame.index
        frames.append(frame)
        if not frame.decision:
            return None
        decisions = sum(f.decision for f in frames)
        return pb.RewardUpdate(frame_index=frame.index, reward=float(len(frame.detections)), decision=decisions)

    def OpenEpisode(self, request, context):
        self._check("OpenEpisode", context)
        if not request.task:
            context.abort(grpc.StatusCode.INVALID_ARGUMENT, "task is required")
        episode_id = f"{len(self.open_requests) + 1:032x}"
        self.open_requests.append(request)
        self.frames[episode_id] = []
        subgoals = [pb.Subgoal(text=s.text, target=s.target, references=s.references) for s in request.plan.subgoals]
        return pb.OpenEpisodeResponse(
            episode_id=episode_id,
            plan=pb.Plan(objects=request.plan.objects, subgoals=subgoals),
            filter=request.filter,
        )

    def StreamFrames(self, request_iterator, context):
        self._check("StreamFrames", context)
        self.stream_gate.wait()
        episode_id = ""
        for message in request_iterator:
            if not episode_id:
                episode_id = message.episode_id
            elif message.episode_id and message.episode_id != episode_id:
                context.abort(grpc.StatusCode.INVALID_ARGUMENT, "episode id changed within the stream")
            update = self._apply(episode_id, message.frame, context)
            if update is not None:
                yield update

    def PushFrames(self, request, context):
        self._check("PushFrames", context)
        updates = [u for u in (self._apply(request.episode_id, f, context) for f in request.frames) if u]
        return pb.PushFramesResponse(updates=updates, frames_seen=len(self.frames[request.episode_id]))

    def StepBatch(self, request_iterator, context):
        """Per message: waits for ``stream_gate``, then answers each entry, an unknown
        episode or an out-of-order index failing only its entry."""
        self._check("StepBatch", context)
        for message in request_iterator:
            self.stream_gate.wait()
            results = []
            for entry in message.frames:
                last = self._last_index.get(entry.episode_id, -1)
                if entry.episode_id not in self.frames:
                    error = pb.EntryError(code=5, message="episode not found", kind="episode_not_found")
                    results.append(pb.StepResult(episode_id=entry.episode_id, error=error))
                elif entry.frame.index <= last:
                    error = pb.EntryError(code=3, message=f"frame index after {last}", kind="invalid_frame")
                    results.append(pb.StepResult(episode_id=entry.episode_id, error=error))
                else:
                    update = self._apply(entry.episode_id, entry.frame, context)
                    results.append(pb.StepResult(episode_id=entry.episode_id, update=update))
            yield pb.StepBatchResponse(results=results)

    def GetEpisode(self, request, context):
        self._check("GetEpisode", context)
        if request.episode_id == SLOW_EPISODE:
            time.sleep(2.0)
        frames = self._episode(request.episode_id, context)
        return pb.GetEpisodeResponse(episode_id=request.episode_id, counters=pb.EpisodeCounters(frames=len(frames)))

    def CloseEpisode(self, request, context):
        self._check("CloseEpisode", context)
        frames = self._episode(request.episode_id, context)
        del self.frames[request.episode_id]
        self.closed.append(request.episode_id)
        self.closed_frames[request.episode_id] = len(frames)
        return pb.CloseEpisodeResponse(summary=pb.EpisodeSummary(frames=len(frames)))


def start(service: RecordingRewardService, credentials: grpc.ServerCredentials | None = None):
    """Serves ``service`` on a free loopback port; returns (server, address)."""
    server = grpc.server(futures.ThreadPoolExecutor(max_workers=8))
    reward_pb2_grpc.add_RewardServiceServicer_to_server(service, server)
    if credentials is None:
        port = server.add_insecure_port("127.0.0.1:0")
    else:
        port = server.add_secure_port("127.0.0.1:0", credentials)
    server.start()
    return server, f"127.0.0.1:{port}"
