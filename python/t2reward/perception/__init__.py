"""Object boxes from pixels, for the service's particle filter.

The scenes report boxes from their simulator's segmentation; the paper takes them from
SAM 2 run on the camera's video. This package holds the sources that make boxes from
frames instead, behind one protocol, and the wrapper that feeds them to
``T2RewardWrapper`` (docs/perception.md):

- ``BoxSource`` (``box_source``): ``start(rgb, detections)``, ``update(rgb)``;
- ``MaskBoxes`` (``mask_boxes``): boxes of a segmentation image (pybullet or MuJoCo);
- ``CsrtTracker`` (``csrt_tracker``): OpenCV's CSRT tracker on RGB frames;
- ``Sam2Boxes`` (``sam2_boxes``): SAM 2's masks, given a predictor or a checkpoint;
- ``PixelBoxes`` (``pixel_boxes``): the gymnasium wrapper putting a source's boxes in
  ``info["detections"]``.

Importing the package imports neither OpenCV nor SAM 2: each loads when its source is
made.
"""

from .box_source import BoxSource, Detection
from .csrt_tracker import CsrtTracker
from .mask_boxes import MaskBoxes
from .pixel_boxes import PixelBoxes
from .sam2_boxes import Sam2Boxes, load_video_predictor, sam2_video_boxes

__all__ = [
    "BoxSource",
    "CsrtTracker",
    "Detection",
    "MaskBoxes",
    "PixelBoxes",
    "Sam2Boxes",
    "load_video_predictor",
    "sam2_video_boxes",
]
