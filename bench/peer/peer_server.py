"""The t2reward API subset the load generator uses, served by grpcio (asyncio) with the
numpy filter: what a Python user would run instead of the Rust service.

- ``OpenEpisode`` with a client-given plan (objects, subgoals, initial status and one
  affordance program per subgoal) and ``image_size``; every program must be the
  *inside* reference program (``inside_affordance.INSIDE_PROGRAM``), which the peer
  evaluates in Python. No VLM, no image.
- ``StreamFrames``: one bidirectional stream per episode, frames in increasing index
  order, a ``RewardUpdate`` for every decision frame (flagged, or every
  ``decision_interval`` frames).
- ``CloseEpisode``: the summary, state freed.

Other calls answer UNIMPLEMENTED. Frames follow the service's rules: a detection's
label must be one of the plan's objects to count, the higher score wins when a label
comes twice, a reference not detected in a frame is taken from the last frame that
showed it, and a subgoal whose target is missing is not observed.

    python -m bench.peer.peer_server --addr 127.0.0.1:0

prints ``peer listening on 127.0.0.1:<port>`` once it serves, and stops on SIGTERM or
SIGINT. It listens on loopback only.
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import math
import secrets
import signal
import time

import grpc

from t2reward.v1 import reward_pb2 as pb
from t2reward.v1 import reward_pb2_grpc as pb_grpc

from .inside_affordance import InsideAffordance, Rect, inside_program
from .numpy_filter import EpisodeTracker, FilterConfig, Observation

# The service's long form of the inside program (``unsatisfied`` spelt out).
_EXPLICIT_UNSATISFIED = "\n\ndef unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"


class RequestError(Exception):
    """A request the peer refuses, with the field it is about."""

    def __init__(self, field: str, message: str, code: grpc.StatusCode = grpc.StatusCode.INVALID_ARGUMENT):
        super().__init__(f"{field}: {message}")
        self.code = code


def _filter_config(settings: pb.FilterSettings, n_subgoals: int) -> FilterConfig:
    def given(name, default):
        return getattr(settings, name) if settings.HasField(name) else default

    if settings.motion == pb.MOTION_MODEL_SWITCHING or settings.likelihood == pb.LIKELIHOOD_MODEL_CALIBRATED:
        raise RequestError("filter", "this peer implements Algorithm 1 only: motion and likelihood must be paper")
    defaults = FilterConfig()
    config = FilterConfig(
        particles=given("particles", defaults.particles),
        alpha=given("alpha", defaults.alpha),
        beta=given("beta", defaults.beta),
        epsilon=given("epsilon", defaults.epsilon),
        completion_threshold=given("completion_threshold", defaults.completion_threshold),
        decision_interval=given("decision_interval", defaults.decision_interval),
        reward_mode="abs" if settings.reward_mode == pb.REWARD_MODE_ABS else "signed",
        subgoal_weights=tuple(settings.subgoal_weights) or None,
        unobserved_motion="propagate" if settings.unobserved_motion == pb.UNOBSERVED_MOTION_PROPAGATE else "hold",
        seed=given("seed", secrets.randbits(64)),
    )
    try:
        config.validate(n_subgoals)
    except ValueError as error:
        raise RequestError("filter", str(error)) from None
    return config


def _rect(box: pb.BoundingBox, field: str) -> Rect:
    rect = (float(box.x1), float(box.y1), float(box.x2), float(box.y2))
    if not all(math.isfinite(v) for v in rect) or rect[0] >= rect[2] or rect[1] >= rect[3]:
        raise RequestError(field, f"corners must be finite with x1 < x2 and y1 < y2, got {rect}")
    return rect


class PeerEpisode:
    """One open episode: the plan's labels, the last box seen of each object, the
    affordance and the numpy tracker."""

    def __init__(self, request: pb.OpenEpisodeRequest):
        if not request.task.strip():
            raise RequestError("task", "must not be empty")
        plan = request.plan
        n = len(plan.subgoals)
        if n == 0:
            raise RequestError("plan.subgoals", "this peer needs the plan given: at least one subgoal")
        if len(plan.initial_status) != n or len(plan.affordances) != n:
            raise RequestError("plan", "initial_status and affordances need one entry per subgoal")
        if not plan.objects:
            raise RequestError("plan.objects", "this peer needs the object labels given")
        size = request.image_size
        if size.width == 0 or size.height == 0:
            raise RequestError("image_size", "this peer takes no image: give width and height")
        self.objects = list(plan.objects)
        labels = set(self.objects)
        self.targets: list[str] = []
        self.references: list[str] = []
        for i, (subgoal, program) in enumerate(zip(plan.subgoals, plan.affordances)):
            if subgoal.target not in labels or len(subgoal.references) != 1 or subgoal.references[0] not in labels:
                raise RequestError(f"plan.subgoals[{i}]", "needs a target and one reference from plan.objects")
            reference = subgoal.references[0]
            short = inside_program(reference)
            if program.strip() not in (short.strip(), (short.rstrip() + _EXPLICIT_UNSATISFIED).strip()):
                raise RequestError(f"plan.affordances[{i}]", "this peer evaluates only the inside reference program")
            self.targets.append(subgoal.target)
            self.references.append(reference)
        self.subgoal_specs = list(plan.subgoals)
        self.programs = list(plan.affordances)
        self.config = _filter_config(request.filter, n)
        self.tracker = EpisodeTracker(self.config, list(plan.initial_status))
        self.initial_status = list(plan.initial_status)
        self.affordance = InsideAffordance(float(size.width), float(size.height))
        self.image_size = (size.width, size.height)
        self.observation = Observation(n)
        self.last_seen: dict[str, Rect] = {}
        self.last_index: int | None = None
        self.unknown_labels = 0
        self.duplicate_labels = 0
        self.opened = time.monotonic()
        self._frame_boxes(request.initial_detections, "initial_detections")

    def _frame_boxes(self, detections, field: str) -> dict[str, Rect]:
        """This frame's box per plan label (the higher score wins), remembered as the
        last seen ones."""
        best: dict[str, tuple[float, Rect]] = {}
        labels = set(self.objects)
        for i, d in enumerate(detections):
            if not d.label.strip():
                raise RequestError(f"{field}[{i}].label", "must not be empty")
            if not (math.isfinite(d.score) and 0.0 <= d.score <= 1.0):
                raise RequestError(f"{field}[{i}].score", f"must be in [0, 1], got {d.score}")
            rect = _rect(d.box, f"{field}[{i}].box")
            if d.label not in labels:
                self.unknown_labels += 1
                continue
            score = d.score or 1.0
            if d.label in best:
                self.duplicate_labels += 1
                if best[d.label][0] >= score:
                    continue
            best[d.label] = (score, rect)
        boxes = {label: rect for label, (_, rect) in best.items()}
        self.last_seen.update(boxes)
        return boxes

    def apply(self, frame: pb.Frame) -> pb.RewardUpdate | None:
        if self.last_index is not None and frame.index <= self.last_index:
            raise RequestError("frame.index", f"must be greater than the previous frame's index {self.last_index}")
        boxes = self._frame_boxes(frame.detections, "frame.detections")
        obs = self.observation
        for i, (target, reference) in enumerate(zip(self.targets, self.references)):
            target_box = boxes.get(target)
            reference_box = self.last_seen.get(reference)
            distances = None
            if target_box is not None and reference_box is not None:
                distances = self.affordance.distances(target_box, reference_box)
            if distances is None:
                obs.set_unobserved(i)
            else:
                obs.set(i, *distances)
        self.last_index = frame.index
        decision = self.tracker.step(obs, frame.decision)
        if decision is None:
            return None
        return pb.RewardUpdate(
            frame_index=frame.index,
            reward=decision.reward,
            h_hat=decision.h_hat.tolist(),
            delta=decision.delta.tolist(),
            done=decision.done,
            decision=decision.number,
        )

    def filter_settings(self) -> pb.FilterSettings:
        c = self.config
        return pb.FilterSettings(
            particles=c.particles,
            alpha=c.alpha,
            beta=c.beta,
            seed=c.seed,
            decision_interval=c.decision_interval,
            reward_mode=pb.REWARD_MODE_ABS if c.reward_mode == "abs" else pb.REWARD_MODE_SIGNED,
            subgoal_weights=self.tracker.reward_weights.tolist(),
            completion_threshold=c.completion_threshold,
            epsilon=c.epsilon,
            trace_length=0,
            unobserved_motion=pb.UNOBSERVED_MOTION_PROPAGATE
            if c.unobserved_motion == "propagate"
            else pb.UNOBSERVED_MOTION_HOLD,
        )

    def plan(self) -> pb.Plan:
        return pb.Plan(
            objects=self.objects,
            subgoals=[
                pb.Subgoal(
                    text=s.text,
                    target=s.target,
                    references=list(s.references),
                    initially_satisfied=h0,
                    affordance=program,
                )
                for s, h0, program in zip(self.subgoal_specs, self.initial_status, self.programs)
            ],
        )

    def summary(self) -> pb.EpisodeSummary:
        t = self.tracker
        counters = pb.EpisodeCounters(
            frames=t.frames,
            decisions=t.decisions,
            degenerate_weights=t.filter.degenerate_weights,
            unobserved=t.unobserved,
            last_frame_index=self.last_index or 0,
            total_reward=t.total_reward,
            unknown_labels=self.unknown_labels,
            duplicate_labels=self.duplicate_labels,
        )
        return pb.EpisodeSummary(
            total_reward=t.total_reward,
            final_h_hat=t.h_hat.tolist(),
            frames=t.frames,
            decisions=t.decisions,
            done=t.done(),
            counters=counters,
            duration_seconds=time.monotonic() - self.opened,
        )


class PeerRewardService(pb_grpc.RewardServiceServicer):
    """OpenEpisode, StreamFrames and CloseEpisode over an in-memory dict of episodes."""

    def __init__(self):
        self.episodes: dict[str, PeerEpisode] = {}

    def _episode(self, episode_id: str) -> PeerEpisode:
        episode = self.episodes.get(episode_id)
        if episode is None:
            raise RequestError("episode_id", f"no open episode {episode_id!r}", grpc.StatusCode.NOT_FOUND)
        return episode

    async def OpenEpisode(self, request, context):
        started = time.monotonic()
        try:
            episode = PeerEpisode(request)
        except RequestError as error:
            await context.abort(error.code, str(error))
        episode_id = secrets.token_hex(16)
        self.episodes[episode_id] = episode
        seconds = time.monotonic() - started
        stages = [
            pb.StageReport(stage=stage, queries=0, seconds=0.0, source="override")
            for stage in ("objects", "subgoals", "initial_status", "affordances")
        ]
        return pb.OpenEpisodeResponse(
            episode_id=episode_id,
            plan=episode.plan(),
            setup=pb.SetupReport(stages=stages, queries=0, seconds=seconds, backend="override"),
            filter=episode.filter_settings(),
            image_size=pb.ImageSize(width=episode.image_size[0], height=episode.image_size[1]),
        )

    async def StreamFrames(self, request_iterator, context):
        # Headers now: a client may wait for them before it sends a frame.
        await context.send_initial_metadata(())
        episode_id = None
        episode = None
        async for request in request_iterator:
            try:
                if episode is None:
                    if not request.episode_id:
                        raise RequestError("episode_id", "the first message of a stream must name the episode")
                    episode_id = request.episode_id
                    episode = self._episode(episode_id)
                elif request.episode_id and request.episode_id != episode_id:
                    raise RequestError("episode_id", f"a stream serves one episode ({episode_id})")
                if not request.HasField("frame"):
                    raise RequestError("frame", "each message must carry a frame")
                update = episode.apply(request.frame)
            except RequestError as error:
                await context.abort(error.code, str(error))
            if update is not None:
                yield update

    async def CloseEpisode(self, request, context):
        try:
            episode = self._episode(request.episode_id)
        except RequestError as error:
            await context.abort(error.code, str(error))
        del self.episodes[request.episode_id]
        return pb.CloseEpisodeResponse(summary=episode.summary())


def _loopback(addr: str) -> tuple[str, int]:
    host, _, port = addr.rpartition(":")
    host = host.strip("[]")
    if not ipaddress.ip_address(host).is_loopback:
        raise SystemExit(f"--addr {addr}: this peer listens on loopback only")
    return host, int(port)


async def serve(addr: str) -> None:
    host, port = _loopback(addr)
    # grpc-core cancels calls beyond a thousand waiting for the application by default;
    # thousands of streams opening at once are the load this peer is measured under.
    server = grpc.aio.server(
        options=[
            ("grpc.server.max_pending_requests", 100_000),
            ("grpc.server.max_pending_requests_hard_limit", 100_000),
        ]
    )
    pb_grpc.add_RewardServiceServicer_to_server(PeerRewardService(), server)
    bound = server.add_insecure_port(f"[{host}]:{port}" if ":" in host else f"{host}:{port}")
    await server.start()
    print(f"peer listening on {host}:{bound}", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    await stop.wait()
    await server.stop(grace=2.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--addr", default="127.0.0.1:0", help="loopback host:port (port 0: any free port)")
    args = parser.parse_args()
    asyncio.run(serve(args.addr))


if __name__ == "__main__":
    main()
