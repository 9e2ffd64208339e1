"""The t2reward API subset the load generator uses, served by grpcio (asyncio) with the
numpy filter: what a Python user would run instead of the Rust service.

- ``OpenEpisode`` with a client-given plan (objects, subgoals, initial status and one
  affordance program per subgoal) and ``image_size``; every program must be the
  *inside* reference program (``inside_affordance.INSIDE_PROGRAM``), which the peer
  evaluates in Python. No VLM, no image. ``OpenEpisodes``: the same for many requests,
  one result each.
- ``StreamFrames``: one bidirectional stream per episode, frames in increasing index
  order, a ``RewardUpdate`` for every decision frame (flagged, or every
  ``decision_interval`` frames).
- ``StepBatch``: one bidirectional stream per vectorised actor, each message one frame
  for each of many episodes, each reply one ``StepResult`` per entry in order. Entries
  fail on their own (an unknown episode NOT_FOUND ``episode_not_found``, a bad frame
  INVALID_ARGUMENT ``invalid_frame``), leaving their episode as it was; entries of one
  episode apply in order. The entries of a message are stepped together: their
  detections checked, the affordance evaluated and the filters of all of them advanced
  in a few numpy calls over the whole message (``inside_distances``,
  ``numpy_filter.step_many``), as a numpy user serving vector envs would.
- ``CloseEpisode``: the summary, state freed.

Other calls answer UNIMPLEMENTED. Frames follow the service's rules: a detection names
its object by ``label`` (one of the plan's objects to count) or by ``label_index`` (its
position in the plan's objects, not both), the higher score wins when an object comes
twice, a reference not detected in a frame is taken from the last frame that showed it,
and a subgoal whose target is missing is not observed.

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
import numpy as np

from t2reward.v1 import reward_pb2 as pb
from t2reward.v1 import reward_pb2_grpc as pb_grpc

from .inside_affordance import InsideAffordance, Rect, inside_distances, inside_program
from .numpy_filter import EpisodeTracker, FilterConfig, Observation, step_many

# The service's long form of the inside program (``unsatisfied`` spelt out).
_EXPLICIT_UNSATISFIED = "\n\ndef unsatisfied(boxes):\n    return workspace() - satisfied(boxes)\n"

# The service's default request limits.
MAX_FRAMES_PER_REQUEST = 1024
MAX_OPEN_PER_REQUEST = 256

_INVALID = grpc.StatusCode.INVALID_ARGUMENT
_NOT_FOUND = grpc.StatusCode.NOT_FOUND


class RequestError(Exception):
    """A request the peer refuses, with the field it is about and the service's error
    kind (as an ``EntryError`` of a batch reports it)."""

    def __init__(self, field: str, message: str, code: grpc.StatusCode = _INVALID, kind: str = "invalid_argument"):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message
        self.code = code
        self.kind = kind

    def entry_error(self) -> pb.EntryError:
        return pb.EntryError(code=self.code.value[0], message=str(self), kind=self.kind)


def _frame_error(index: int, field: str, message: str) -> RequestError:
    return RequestError(f"frame {index}: {field}", message, kind="invalid_frame")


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
    """One open episode: the plan's objects, the last box seen of each object (an
    ``objects x 4`` array and a mask of the objects seen so far), the affordance and the
    numpy tracker."""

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
        self.object_index: dict[str, int] = {}
        for i, label in enumerate(self.objects):
            self.object_index.setdefault(label, i)
        targets, references = [], []
        for i, (subgoal, program) in enumerate(zip(plan.subgoals, plan.affordances)):
            if (
                subgoal.target not in self.object_index
                or len(subgoal.references) != 1
                or subgoal.references[0] not in self.object_index
            ):
                raise RequestError(f"plan.subgoals[{i}]", "needs a target and one reference from plan.objects")
            reference = subgoal.references[0]
            short = inside_program(reference)
            if program.strip() not in (short.strip(), (short.rstrip() + _EXPLICIT_UNSATISFIED).strip()):
                raise RequestError(f"plan.affordances[{i}]", "this peer evaluates only the inside reference program")
            targets.append(self.object_index[subgoal.target])
            references.append(self.object_index[reference])
        self.targets = targets
        self.references = references
        self.target_index = np.array(targets, dtype=np.intp)
        self.reference_index = np.array(references, dtype=np.intp)
        # Episodes of one layout share where their subgoals' objects are.
        self.layout = (len(self.objects), tuple(targets), tuple(references))
        self.subgoal_specs = list(plan.subgoals)
        self.programs = list(plan.affordances)
        self.config = _filter_config(request.filter, n)
        self.tracker = EpisodeTracker(self.config, list(plan.initial_status))
        self.initial_status = list(plan.initial_status)
        self.affordance = InsideAffordance(float(size.width), float(size.height))
        self.inv_diagonal = 1.0 / self.affordance.diagonal
        self.image_size = (size.width, size.height)
        self.observation = Observation(n)
        self.last_box = np.zeros((len(self.objects), 4))
        self.seen = np.zeros(len(self.objects), dtype=bool)
        self.last_index: int | None = None
        self.unknown_labels = 0
        self.duplicate_labels = 0
        self.opened = time.monotonic()
        boxes, unknown, duplicates = self.frame_boxes(request.initial_detections, "initial_detections", by_index=False)
        self._remember(boxes, unknown, duplicates)

    @property
    def n_objects(self) -> int:
        return len(self.objects)

    @property
    def n_subgoals(self) -> int:
        return len(self.targets)

    def frame_boxes(self, detections, field: str, by_index: bool) -> tuple[dict[int, Rect], int, int]:
        """One frame's box per plan object (by index; the higher score wins), with the
        counts of unknown labels and of duplicates. Checks every detection, in order;
        the episode is left as it is."""
        best: dict[int, tuple[float, Rect]] = {}
        unknown = duplicates = 0
        index_of = self.object_index
        for i, d in enumerate(detections):
            if d.HasField("label_index"):
                if not by_index:
                    raise RequestError(
                        f"{field}[{i}].label_index",
                        "is accepted only in the frames of an open episode; name the object by label here",
                    )
                if d.label:
                    raise RequestError(f"{field}[{i}].label_index", "is set together with label; give one of them")
                obj = d.label_index
                if obj >= len(self.objects):
                    n = len(self.objects)
                    raise RequestError(
                        f"{field}[{i}].label_index",
                        f"is {obj}, but the episode's plan has {n} objects (indices 0..{n})",
                    )
            elif not d.label.strip():
                raise RequestError(f"{field}[{i}].label", "must not be empty (name the object, or give label_index)")
            else:
                obj = index_of.get(d.label, -1)
            if not (math.isfinite(d.score) and 0.0 <= d.score <= 1.0):
                raise RequestError(f"{field}[{i}].score", f"must be in [0, 1], got {d.score}")
            rect = _rect(d.box, f"{field}[{i}].box")
            if obj < 0:
                unknown += 1
                continue
            score = d.score or 1.0
            if obj in best:
                duplicates += 1
                if best[obj][0] >= score:
                    continue
            best[obj] = (score, rect)
        return {obj: rect for obj, (_, rect) in best.items()}, unknown, duplicates

    def _remember(self, boxes: dict[int, Rect], unknown: int, duplicates: int) -> None:
        for obj, rect in boxes.items():
            self.last_box[obj] = rect
            self.seen[obj] = True
        self.unknown_labels += unknown
        self.duplicate_labels += duplicates

    def check_frame(self, frame: pb.Frame) -> RequestError | None:
        """Why ``frame`` is refused (the first problem, in order), or None."""
        if self.last_index is not None and frame.index <= self.last_index:
            return _frame_error(
                frame.index, "index", f"must be greater than the previous frame's index {self.last_index}"
            )
        try:
            self.frame_boxes(frame.detections, "detections", by_index=True)
        except RequestError as error:
            return _frame_error(frame.index, error.field, error.message)
        return None

    def apply(self, frame: pb.Frame) -> pb.RewardUpdate | None:
        """One frame on its own (the StreamFrames path): the affordance per subgoal in
        Python, then the filter."""
        if self.last_index is not None and frame.index <= self.last_index:
            raise self.check_frame(frame)
        try:
            boxes, unknown, duplicates = self.frame_boxes(frame.detections, "detections", by_index=True)
        except RequestError as error:
            raise _frame_error(frame.index, error.field, error.message) from None
        obs = self.observation
        last_box, seen = self.last_box, self.seen
        for i, (target, reference) in enumerate(zip(self.targets, self.references)):
            target_box = boxes.get(target)
            reference_box = boxes.get(reference)
            if reference_box is None and seen[reference]:
                reference_box = tuple(last_box[reference].tolist())
            distances = None
            if target_box is not None and reference_box is not None:
                distances = self.affordance.distances(target_box, reference_box)
            if distances is None:
                obs.set_unobserved(i)
            else:
                obs.set(i, *distances)
        self._remember(boxes, unknown, duplicates)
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
            motion=pb.MOTION_MODEL_PAPER,
            likelihood=pb.LIKELIHOOD_MODEL_PAPER,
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


def _is_episode_id(episode_id: str) -> bool:
    return len(episode_id) == 32 and all(c in "0123456789abcdef" for c in episode_id)


class PeerRewardService(pb_grpc.RewardServiceServicer):
    """OpenEpisode(s), StreamFrames, StepBatch and CloseEpisode over an in-memory dict
    of episodes."""

    def __init__(self):
        self.episodes: dict[str, PeerEpisode] = {}
        self.closed: set[str] = set()

    def _missing(self, episode_id: str) -> RequestError:
        if not _is_episode_id(episode_id):
            return RequestError(
                "episode_id", f"expected the 32 hex digits that OpenEpisode returned, got {episode_id!r}"
            )
        if episode_id in self.closed:
            return RequestError(
                "episode_id", f"episode {episode_id} not found: it was closed", _NOT_FOUND, "episode_closed"
            )
        return RequestError("episode_id", f"episode {episode_id} not found", _NOT_FOUND, "episode_not_found")

    def _episode(self, episode_id: str) -> PeerEpisode:
        episode = self.episodes.get(episode_id)
        if episode is None:
            raise self._missing(episode_id)
        return episode

    def _open(self, request: pb.OpenEpisodeRequest) -> pb.OpenEpisodeResponse:
        started = time.monotonic()
        episode = PeerEpisode(request)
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

    async def OpenEpisode(self, request, context):
        try:
            return self._open(request)
        except RequestError as error:
            await context.abort(error.code, str(error))

    async def OpenEpisodes(self, request, context):
        if len(request.episodes) > MAX_OPEN_PER_REQUEST:
            await context.abort(_INVALID, f"episodes: at most {MAX_OPEN_PER_REQUEST} per request")
        results = []
        for i, entry in enumerate(request.episodes):
            try:
                results.append(pb.OpenResult(episode=self._open(entry)))
            except RequestError as error:
                failed = RequestError(f"episodes[{i}].{error.field}", error.message, error.code, error.kind)
                results.append(pb.OpenResult(error=failed.entry_error()))
        return pb.OpenEpisodesResponse(results=results)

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
                if self.episodes.get(episode_id) is not episode:
                    raise self._missing(episode_id)
                update = episode.apply(request.frame)
            except RequestError as error:
                await context.abort(error.code, str(error))
            if update is not None:
                yield update

    async def StepBatch(self, request_iterator, context):
        await context.send_initial_metadata(())
        async for request in request_iterator:
            if len(request.frames) > MAX_FRAMES_PER_REQUEST:
                await context.abort(
                    _INVALID, f"frames: {len(request.frames)} entries, at most {MAX_FRAMES_PER_REQUEST} per request"
                )
            yield self.step_batch(request)

    def step_batch(self, request: pb.StepBatchRequest) -> pb.StepBatchResponse:
        """One result per entry, in order. The entries naming distinct episodes are
        stepped together; an episode named again in the same message is stepped again
        after the others, in the order of its entries."""
        entries = request.frames
        # Per entry: an EntryError, or the frame index and its decision (None when the
        # frame was not a decision).
        outcomes: list = [None] * len(entries)
        ids = [entry.episode_id for entry in entries]
        if len(set(ids)) == len(ids):
            self._step_together(entries, range(len(entries)), outcomes)
        else:
            rounds: list[list[int]] = []
            seen: dict[str, int] = {}
            for position, episode_id in enumerate(ids):
                occurrence = seen.get(episode_id, 0)
                seen[episode_id] = occurrence + 1
                if occurrence == len(rounds):
                    rounds.append([])
                rounds[occurrence].append(position)
            for positions in rounds:
                self._step_together(entries, positions, outcomes)
        # Filled in place: several times faster than building each result and copying
        # it in.
        response = pb.StepBatchResponse()
        add = response.results.add
        for episode_id, outcome in zip(ids, outcomes):
            result = add()
            result.episode_id = episode_id
            if type(outcome) is tuple:
                index, decision = outcome
                if decision is not None:
                    update = result.update
                    update.SetInParent()
                    update.frame_index = index
                    update.reward = decision.reward
                    update.h_hat.extend(decision.h_hat.tolist())
                    update.delta.extend(decision.delta.tolist())
                    update.done = decision.done
                    update.decision = decision.number
            else:
                result.error.CopyFrom(outcome)
        return response

    def _step_together(self, entries, positions, outcomes: list) -> None:
        """Steps the entries at ``positions`` (distinct episodes), filling their outcomes.

        In Python, per entry: the episode, the frame index, and every detection's object
        (by label or label_index), score and box into one row of a table. Then in numpy
        over the table: the scores and boxes checked, the higher score kept per object,
        the boxes of this frame over the last seen ones, the affordance of every subgoal
        and the filter step of every episode."""
        episodes = self.episodes
        taken: list[int] = []
        stepped: list[PeerEpisode] = []
        indices: list[int] = []
        flags: list[bool] = []
        # Seven numbers per detection: entry, object (-1: unknown label), score, box.
        rows: list[float] = []
        for position in positions:
            entry = entries[position]
            episode_id = entry.episode_id
            if not entry.HasField("frame"):
                outcomes[position] = RequestError("frame", "each entry must carry a frame").entry_error()
                continue
            episode = episodes.get(episode_id)
            if episode is None:
                outcomes[position] = self._missing(episode_id).entry_error()
                continue
            frame = entry.frame
            last = episode.last_index
            if last is not None and frame.index <= last:
                outcomes[position] = episode.check_frame(frame).entry_error()
                continue
            b = len(stepped)
            start = len(rows)
            index_of = episode.object_index
            n_objects = len(episode.objects)
            named = True
            for d in frame.detections:
                label = d.label
                if label:
                    obj = index_of.get(label, -1)
                    if (obj < 0 and not label.strip()) or d.HasField("label_index"):
                        named = False
                        break
                elif d.HasField("label_index"):
                    obj = d.label_index
                    if obj >= n_objects:
                        named = False
                        break
                else:
                    named = False
                    break
                box = d.box
                rows.extend((b, obj, d.score, box.x1, box.y1, box.x2, box.y2))
            if not named:
                del rows[start:]
                outcomes[position] = episode.check_frame(frame).entry_error()
                continue
            taken.append(position)
            stepped.append(episode)
            indices.append(frame.index)
            flags.append(frame.decision)
        if not stepped:
            return

        table = np.fromiter(rows, dtype=np.float64, count=len(rows)).reshape(-1, 7)
        entry_of = table[:, 0].astype(np.intp)
        score, box = table[:, 2], table[:, 3:]
        with np.errstate(invalid="ignore"):
            good = (
                np.isfinite(box).all(axis=1)
                & (box[:, 0] < box[:, 2])
                & (box[:, 1] < box[:, 3])
                & (score >= 0.0)
                & (score <= 1.0)
            )
        if not good.all():
            refused = np.zeros(len(stepped), dtype=bool)
            refused[entry_of[~good]] = True
            for b in np.flatnonzero(refused).tolist():
                position = taken[b]
                outcomes[position] = stepped[b].check_frame(entries[position].frame).entry_error()
            kept = ~refused
            keep_row = kept[entry_of]
            renumber = np.cumsum(kept) - 1
            table = table[keep_row]
            entry_of = renumber[entry_of[keep_row]]
            score, box = table[:, 2], table[:, 3:]
            chosen = np.flatnonzero(kept).tolist()
            taken = [taken[b] for b in chosen]
            stepped = [stepped[b] for b in chosen]
            indices = [indices[b] for b in chosen]
            flags = [flags[b] for b in chosen]
            if not stepped:
                return
        g = len(stepped)

        # This frame's box per object: the known objects' rows, the higher score
        # winning (the first one on a tie).
        n_objects = [len(e.objects) for e in stepped]
        offsets = np.zeros(g, dtype=np.intp)
        np.cumsum(n_objects[:-1], out=offsets[1:])
        obj = table[:, 1].astype(np.intp)
        known = obj >= 0
        unknown = None
        if not known.all():
            unknown = np.bincount(entry_of[~known], minlength=g).tolist()
            entry_of, obj, score, box = entry_of[known], obj[known], score[known], box[known]
        key = offsets[entry_of] + obj
        duplicates = None
        total_objects = sum(n_objects)
        if len(key) and np.bincount(key, minlength=total_objects).max() > 1:
            score = np.where(score == 0.0, 1.0, score)
            order = np.lexsort((-np.arange(len(key)), score, key))
            last_of_key = np.ones(len(key), dtype=bool)
            last_of_key[:-1] = key[order][1:] != key[order][:-1]
            winners = order[last_of_key]
            duplicates = (np.bincount(entry_of, minlength=g) - np.bincount(entry_of[winners], minlength=g)).tolist()
            key, box = key[winners], box[winners]
        boxes = np.concatenate([e.last_box for e in stepped])
        seen = np.concatenate([e.seen for e in stepped])
        present = np.zeros(total_objects, dtype=bool)
        boxes[key] = box
        present[key] = True
        seen |= present

        # The affordance of every subgoal of every entry.
        layouts = {e.layout for e in stepped}
        if len(layouts) == 1:
            # Every episode with the same objects and subgoals (the sub-envs of a vector).
            first = stepped[0]
            targets = (offsets[:, None] + first.target_index).ravel()
            references = (offsets[:, None] + first.reference_index).ravel()
            n_subgoals = [len(first.targets)] * g
        else:
            n_subgoals = [len(e.targets) for e in stepped]
            row_offsets = np.repeat(offsets, n_subgoals)
            targets = row_offsets + np.concatenate([e.target_index for e in stepped])
            references = row_offsets + np.concatenate([e.reference_index for e in stepped])
        sizes = {e.image_size for e in stepped}
        if len(sizes) == 1:
            episode = stepped[0]
            width, height = episode.affordance.width, episode.affordance.height
            inv_diagonal = episode.inv_diagonal
        else:
            width = np.repeat([e.affordance.width for e in stepped], n_subgoals)
            height = np.repeat([e.affordance.height for e in stepped], n_subgoals)
            inv_diagonal = np.repeat([e.inv_diagonal for e in stepped], n_subgoals)
        d0, d1, valid = inside_distances(boxes[targets], boxes[references], width, height, inv_diagonal)
        observed = present[targets] & seen[references] & valid

        decisions = step_many([e.tracker for e in stepped], d0, d1, observed, flags)

        starts = offsets.tolist()
        for b, episode in enumerate(stepped):
            start = starts[b]
            stop = start + len(episode.objects)
            episode.last_box = boxes[start:stop]
            episode.seen = seen[start:stop]
            episode.last_index = indices[b]
            if unknown is not None:
                episode.unknown_labels += unknown[b]
            if duplicates is not None:
                episode.duplicate_labels += duplicates[b]
            outcomes[taken[b]] = (indices[b], decisions[b])

    async def CloseEpisode(self, request, context):
        try:
            episode = self._episode(request.episode_id)
        except RequestError as error:
            await context.abort(error.code, str(error))
        del self.episodes[request.episode_id]
        self.closed.add(request.episode_id)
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
