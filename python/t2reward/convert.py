"""Conversions from Python values (numpy images, detection tuples, keyword options)
to the t2reward.v1 messages."""

from __future__ import annotations

import io
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .v1 import reward_pb2 as pb

DetectionLike = Sequence[Any] | Mapping[str, Any] | pb.Detection
"""``(label, x1, y1, x2, y2)`` or ``(label, x1, y1, x2, y2, score)``, a mapping
with those keys (``score`` optional), or a ``Detection`` message."""

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
JPEG_MAGIC = b"\xff\xd8\xff"

FILTER_OPTIONS = tuple(pb.FilterSettings.DESCRIPTOR.fields_by_name)
"""Keyword options ``open_episode`` takes for the filter: the FilterSettings fields."""


def enum_value(field_name: str, value: str | int) -> int:
    """The number of an enum FilterSettings field's value, given as a number or by its
    name with or without the type's prefix, in any case: ``reward_mode="abs"`` is
    REWARD_MODE_ABS."""
    enum = pb.FilterSettings.DESCRIPTOR.fields_by_name[field_name].enum_type
    if not isinstance(value, str):
        return int(value)
    names = {v.name.lower(): v.number for v in enum.values}
    prefix = enum.values[0].name.rsplit("_", 1)[0].lower() + "_"  # REWARD_MODE_UNSPECIFIED -> reward_mode_
    key = value.lower()
    number = names.get(key, names.get(prefix + key))
    if number is None:
        short = sorted(n.removeprefix(prefix) for n in names)
        raise ValueError(f"{field_name} must be one of {short}, not {value!r}")
    return number


def encode_image(image: np.ndarray | bytes | bytearray | memoryview) -> bytes:
    """PNG bytes of an HxWx3 (or HxWx4, or HxW) uint8 array; encoded PNG or JPEG
    bytes pass through unchanged."""
    if isinstance(image, (bytes, bytearray, memoryview)):
        data = bytes(image)
        if not (data.startswith(PNG_MAGIC) or data.startswith(JPEG_MAGIC)):
            raise ValueError("image bytes must be PNG or JPEG")
        return data
    array = np.asarray(image)
    if array.dtype != np.uint8:
        raise ValueError(f"image must be uint8, not {array.dtype}")
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] in (3, 4))):
        raise ValueError(f"image must be HxW, HxWx3 or HxWx4, not {array.shape}")
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(array)).save(buffer, format="PNG", compress_level=1)
    return buffer.getvalue()


def image_size(image: np.ndarray | bytes | bytearray | memoryview) -> tuple[int, int]:
    """(width, height) of an image array or encoded image."""
    if isinstance(image, (bytes, bytearray, memoryview)):
        from PIL import Image

        with Image.open(io.BytesIO(bytes(image))) as decoded:
            return decoded.size
    array = np.asarray(image)
    return int(array.shape[1]), int(array.shape[0])


def to_detection(detection: DetectionLike, label_indices: Mapping[str, int] | None = None) -> pb.Detection:
    """A Detection message. With ``label_indices`` (an open episode's plan objects by
    label, ``Episode.label_indices``), a label found there is sent as its
    ``label_index`` instead of its name; other labels go by name (the server ignores
    and counts them as it does any label outside the plan)."""
    if isinstance(detection, pb.Detection):
        return detection
    if isinstance(detection, Mapping):
        label = detection["label"]
        box = [detection[k] for k in ("x1", "y1", "x2", "y2")]
        score = detection.get("score", 0.0)
    else:
        if len(detection) not in (5, 6):
            raise ValueError(f"a detection is (label, x1, y1, x2, y2[, score]), not {detection!r}")
        label, *box = detection[:5]
        score = detection[5] if len(detection) == 6 else 0.0
    x1, y1, x2, y2 = (float(v) for v in box)
    message = pb.Detection(box=pb.BoundingBox(x1=x1, y1=y1, x2=x2, y2=y2), score=float(score))
    label = str(label)
    index = label_indices.get(label) if label_indices is not None else None
    if index is None:
        message.label = label
    else:
        message.label_index = index
    return message


def to_frame(
    index: int,
    detections: Iterable[DetectionLike],
    decision: bool = False,
    label_indices: Mapping[str, int] | None = None,
) -> pb.Frame:
    return pb.Frame(
        index=int(index),
        detections=[to_detection(d, label_indices) for d in detections],
        decision=bool(decision),
    )


def label_indices(objects: Iterable[str]) -> dict[str, int]:
    """Each object label's index in a plan's ``objects`` (the first, should one repeat)."""
    indices: dict[str, int] = {}
    for i, label in enumerate(objects):
        indices.setdefault(label, i)
    return indices


def filter_settings(**options: Any) -> pb.FilterSettings:
    """FilterSettings from keyword options named like its fields; enum fields take
    short names (``reward_mode="signed"``). Options left out (or None) take the
    server's defaults."""
    unknown = sorted(set(options) - set(FILTER_OPTIONS))
    if unknown:
        raise TypeError(f"unknown filter options {unknown}; known: {list(FILTER_OPTIONS)}")
    settings = pb.FilterSettings()
    for name, value in options.items():
        if value is None:
            continue
        if pb.FilterSettings.DESCRIPTOR.fields_by_name[name].enum_type is not None:
            setattr(settings, name, enum_value(name, value))
        elif name == "subgoal_weights":
            settings.subgoal_weights.extend(float(w) for w in value)
        else:
            setattr(settings, name, value)
    return settings


def plan_overrides(plan: pb.PlanOverrides | Mapping[str, Any]) -> pb.PlanOverrides:
    """PlanOverrides from a message or a mapping with any of ``objects``,
    ``subgoals`` (SubgoalSpec, mappings or objects with text/target/references),
    ``initial_status`` and ``affordances``."""
    if isinstance(plan, pb.PlanOverrides):
        return plan
    unknown = sorted(set(plan) - {"objects", "subgoals", "initial_status", "affordances"})
    if unknown:
        raise TypeError(f"unknown plan overrides {unknown}")
    subgoals = []
    for subgoal in plan.get("subgoals", ()):
        if isinstance(subgoal, pb.SubgoalSpec):
            subgoals.append(subgoal)
        elif isinstance(subgoal, Mapping):
            subgoals.append(pb.SubgoalSpec(**subgoal))
        else:
            subgoals.append(
                pb.SubgoalSpec(text=subgoal.text, target=subgoal.target, references=list(subgoal.references))
            )
    return pb.PlanOverrides(
        objects=list(plan.get("objects", ())),
        subgoals=subgoals,
        initial_status=[bool(s) for s in plan.get("initial_status", ())],
        affordances=list(plan.get("affordances", ())),
    )
