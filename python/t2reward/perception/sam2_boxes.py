"""``Sam2Boxes``: boxes from SAM 2's masks, for those who have a SAM 2 checkpoint.

The paper takes its boxes from SAM 2 (Segment Anything 2) run on the episode's video,
prompted with the first frame's boxes. SAM 2 is a large PyTorch model with its own
package (``sam2``) and weights, neither of which this project installs or downloads;
so this module imports ``sam2`` only when asked to build a predictor
(``Sam2Boxes.from_checkpoint``, ``load_video_predictor``), and otherwise works with a
predictor object the caller built, calling only the methods of SAM 2's public API:

- the image predictor (``sam2.sam2_image_predictor.SAM2ImagePredictor``):
  ``set_image(rgb)`` and ``predict(box=..., multimask_output=False)``. This is the
  online source, ``Sam2Boxes``: each frame, each object is segmented from a box prompt,
  its box in the frame before, and its new box is its mask's extent.
- the video predictor (``sam2.sam2_video_predictor.SAM2VideoPredictor``):
  ``init_state(video_path=...)``, ``add_new_points_or_box(...)`` and
  ``propagate_in_video(...)``. It reads a whole recorded video up front, so it is no
  frame-by-frame source; ``sam2_video_boxes`` runs it over a recording instead.

Masks become boxes through ``t2reward.envs.bounding_boxes.boxes_from_mask``, the
scenes' own function, so a SAM 2 box and a mask box mean the same pixels.
docs/perception.md says how to point these at a checkpoint.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..envs.bounding_boxes import MIN_VISIBLE_PIXELS, boxes_from_mask
from .box_source import Detection

MIN_SCORE = 0.5
"""The least predicted mask quality (SAM's IoU estimate) an image-predictor mask needs
for its object to count as found."""

INSTALL_HINT = (
    "SAM 2 is not installed: pip install sam2 (it needs torch), get a checkpoint (e.g. "
    "sam2.1_hiera_tiny.pt) and pass its path with the model's config name; see docs/perception.md"
)


def _sam2() -> Any:
    try:
        import sam2.build_sam as build_sam
    except ImportError as error:
        raise ImportError(INSTALL_HINT) from error
    return build_sam


def _device(device: str | None) -> str:
    if device is not None:
        return device
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


def _numpy(value: Any) -> np.ndarray:
    """A numpy array of an array or a torch tensor (on any device)."""
    if hasattr(value, "detach"):
        value = value.detach().float().cpu().numpy()
    return np.asarray(value)


def mask_box(label: str, mask: np.ndarray, min_pixels: int = MIN_VISIBLE_PIXELS) -> Detection | None:
    """The box of a boolean (or 0/1) HxW mask, None with fewer than ``min_pixels``."""
    found = boxes_from_mask(np.asarray(mask) > 0.5, {1: label}, min_pixels)
    return found[0] if found else None


class Sam2Boxes:
    """A ``BoxSource`` over a SAM 2 image predictor (see the module doc).

    ``start`` segments each seeded object from its box; ``update`` from its box in the
    frame before. An object whose best mask has a predicted quality under
    ``min_score`` or fewer than ``min_pixels`` pixels is lost, absent from then on
    (nothing is re-seeded; the image predictor has no memory to find it again by)."""

    def __init__(self, predictor: Any, *, min_score: float = MIN_SCORE, min_pixels: int = MIN_VISIBLE_PIXELS):
        missing = [name for name in ("set_image", "predict") if not callable(getattr(predictor, name, None))]
        if missing:
            video = callable(getattr(predictor, "propagate_in_video", None))
            hint = " (a video predictor: run it over a recording with sam2_video_boxes)" if video else ""
            raise TypeError(f"{type(predictor).__name__} is no SAM 2 image predictor: it lacks {missing}{hint}")
        self.predictor = predictor
        self.min_score = float(min_score)
        self.min_pixels = int(min_pixels)
        self._boxes: dict[str, Detection] = {}
        self.lost: list[str] = []
        """Labels lost this episode, in the order they were lost."""

    @classmethod
    def from_checkpoint(
        cls, config: str, checkpoint: str | Path, *, device: str | None = None, **options: Any
    ) -> Sam2Boxes:
        """Builds SAM 2's image predictor from a model config name (as ``sam2``
        names them, e.g. ``configs/sam2.1/sam2.1_hiera_t.yaml``) and the path of its
        checkpoint; ``device`` defaults to CUDA when torch has it. Needs ``sam2``."""
        build_sam = _sam2()
        from sam2.sam2_image_predictor import SAM2ImagePredictor

        model = build_sam.build_sam2(config, str(checkpoint), device=_device(device))
        return cls(SAM2ImagePredictor(model), **options)

    def start(self, rgb: np.ndarray, detections: Sequence[Detection]) -> list[Detection]:
        self._boxes, self.lost = {}, []
        self.predictor.set_image(np.asarray(rgb)[:, :, :3])
        for detection in detections:
            label, x1, y1, x2, y2 = detection[:5]
            self._boxes[str(label)] = (str(label), int(x1), int(y1), int(x2), int(y2))
        return self._segment()

    def update(self, rgb: np.ndarray) -> list[Detection]:
        self.predictor.set_image(np.asarray(rgb)[:, :, :3])
        return self._segment()

    @property
    def tracked(self) -> list[str]:
        """Labels still followed."""
        return list(self._boxes)

    def _segment(self) -> list[Detection]:
        """Each followed object's mask on the image set, from its last box."""
        found = []
        for label, (_, x1, y1, x2, y2) in list(self._boxes.items()):
            masks, scores, _ = self.predictor.predict(
                box=np.array([x1, y1, x2, y2], dtype=np.float32), multimask_output=False
            )
            scores = _numpy(scores).reshape(-1)
            best = int(np.argmax(scores)) if scores.size else 0
            box = None
            if scores.size and scores[best] >= self.min_score:
                box = mask_box(label, _numpy(masks)[best], self.min_pixels)
            if box is None:
                del self._boxes[label]
                self.lost.append(label)
                continue
            self._boxes[label] = box
            found.append(box)
        return found


def load_video_predictor(config: str, checkpoint: str | Path, *, device: str | None = None) -> Any:
    """SAM 2's video predictor from a model config name and a checkpoint path (see
    ``Sam2Boxes.from_checkpoint``). Needs ``sam2``."""
    return _sam2().build_sam2_video_predictor(config, str(checkpoint), device=_device(device))


def sam2_video_boxes(
    predictor: Any,
    video_path: str | Path,
    detections: Sequence[Detection],
    *,
    min_pixels: int = MIN_VISIBLE_PIXELS,
) -> list[list[Detection]]:
    """Boxes of every frame of a recorded video by SAM 2's video predictor, prompted
    with the first frame's boxes: one list of boxes per frame, in frame order, each in
    the order of ``detections``; an object SAM 2 finds no pixels of in a frame (its
    mask logits all at most 0) is absent from it. ``video_path`` is what SAM 2's
    ``init_state`` reads: a folder of JPEG frames named by their index (00000.jpg, ...)
    or an MP4 file."""
    state = predictor.init_state(video_path=str(video_path))
    labels: dict[int, str] = {}
    for obj_id, detection in enumerate(detections):
        labels[obj_id] = str(detection[0])
        prompt = np.array([float(v) for v in detection[1:5]], dtype=np.float32)
        predictor.add_new_points_or_box(inference_state=state, frame_idx=0, obj_id=obj_id, box=prompt)
    frames: dict[int, list[Detection]] = {}
    for frame_idx, obj_ids, mask_logits in predictor.propagate_in_video(state):
        logits = _numpy(mask_logits)
        found = {}
        for k, obj_id in enumerate(obj_ids):
            mask = logits[k].reshape(logits.shape[-2:]) > 0.0
            box = mask_box(labels[int(obj_id)], mask, min_pixels)
            if box is not None:
                found[int(obj_id)] = box
        frames[int(frame_idx)] = [found[i] for i in sorted(found)]
    return [frames[i] for i in sorted(frames)]
