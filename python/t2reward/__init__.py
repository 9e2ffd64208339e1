"""t2reward: temporally consistent rewards for robot manipulation, from Python.

``Client`` talks to the service; ``t2reward.gym.T2RewardWrapper`` puts its rewards
into a gymnasium env, and ``t2reward.vector`` into SB3 and gymnasium vector envs (one
StepBatch message per vector step). Importing the package registers the tabletop scenes with
gymnasium (``gymnasium.make("PlaceSameColor-v0")``); pybullet loads only when one is
made.
"""

from . import envs as envs
from .batch_stream import BatchStream, StepResult
from .client import Client, Episode, open_request
from .errors import (
    Cancelled,
    DeadlineExceeded,
    EpisodeNotFound,
    FailedPrecondition,
    InternalError,
    InvalidArgument,
    PermissionDenied,
    ResourceExhausted,
    StreamClosed,
    T2RewardError,
    Unauthenticated,
    Unavailable,
    Unimplemented,
)
from .frame_stream import FrameStream

__version__ = "0.1.0"

__all__ = [
    "BatchStream",
    "Cancelled",
    "Client",
    "DeadlineExceeded",
    "Episode",
    "EpisodeNotFound",
    "FailedPrecondition",
    "FrameStream",
    "InternalError",
    "InvalidArgument",
    "PermissionDenied",
    "ResourceExhausted",
    "StepResult",
    "StreamClosed",
    "T2RewardError",
    "Unauthenticated",
    "Unavailable",
    "Unimplemented",
    "open_request",
]
