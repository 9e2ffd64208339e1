from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from typing import ClassVar as _ClassVar, Iterable as _Iterable, Mapping as _Mapping, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class RewardMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    REWARD_MODE_UNSPECIFIED: _ClassVar[RewardMode]
    REWARD_MODE_SIGNED: _ClassVar[RewardMode]
    REWARD_MODE_ABS: _ClassVar[RewardMode]

class MotionModel(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    MOTION_MODEL_UNSPECIFIED: _ClassVar[MotionModel]
    MOTION_MODEL_PAPER: _ClassVar[MotionModel]
    MOTION_MODEL_SWITCHING: _ClassVar[MotionModel]

class LikelihoodModel(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    LIKELIHOOD_MODEL_UNSPECIFIED: _ClassVar[LikelihoodModel]
    LIKELIHOOD_MODEL_PAPER: _ClassVar[LikelihoodModel]
    LIKELIHOOD_MODEL_CALIBRATED: _ClassVar[LikelihoodModel]

class UnobservedMotion(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    UNOBSERVED_MOTION_UNSPECIFIED: _ClassVar[UnobservedMotion]
    UNOBSERVED_MOTION_HOLD: _ClassVar[UnobservedMotion]
    UNOBSERVED_MOTION_PROPAGATE: _ClassVar[UnobservedMotion]
REWARD_MODE_UNSPECIFIED: RewardMode
REWARD_MODE_SIGNED: RewardMode
REWARD_MODE_ABS: RewardMode
MOTION_MODEL_UNSPECIFIED: MotionModel
MOTION_MODEL_PAPER: MotionModel
MOTION_MODEL_SWITCHING: MotionModel
LIKELIHOOD_MODEL_UNSPECIFIED: LikelihoodModel
LIKELIHOOD_MODEL_PAPER: LikelihoodModel
LIKELIHOOD_MODEL_CALIBRATED: LikelihoodModel
UNOBSERVED_MOTION_UNSPECIFIED: UnobservedMotion
UNOBSERVED_MOTION_HOLD: UnobservedMotion
UNOBSERVED_MOTION_PROPAGATE: UnobservedMotion

class BoundingBox(_message.Message):
    __slots__ = ("x1", "y1", "x2", "y2")
    X1_FIELD_NUMBER: _ClassVar[int]
    Y1_FIELD_NUMBER: _ClassVar[int]
    X2_FIELD_NUMBER: _ClassVar[int]
    Y2_FIELD_NUMBER: _ClassVar[int]
    x1: float
    y1: float
    x2: float
    y2: float
    def __init__(self, x1: _Optional[float] = ..., y1: _Optional[float] = ..., x2: _Optional[float] = ..., y2: _Optional[float] = ...) -> None: ...

class Detection(_message.Message):
    __slots__ = ("label", "box", "score", "label_index")
    LABEL_FIELD_NUMBER: _ClassVar[int]
    BOX_FIELD_NUMBER: _ClassVar[int]
    SCORE_FIELD_NUMBER: _ClassVar[int]
    LABEL_INDEX_FIELD_NUMBER: _ClassVar[int]
    label: str
    box: BoundingBox
    score: float
    label_index: int
    def __init__(self, label: _Optional[str] = ..., box: _Optional[_Union[BoundingBox, _Mapping]] = ..., score: _Optional[float] = ..., label_index: _Optional[int] = ...) -> None: ...

class Frame(_message.Message):
    __slots__ = ("index", "detections", "decision")
    INDEX_FIELD_NUMBER: _ClassVar[int]
    DETECTIONS_FIELD_NUMBER: _ClassVar[int]
    DECISION_FIELD_NUMBER: _ClassVar[int]
    index: int
    detections: _containers.RepeatedCompositeFieldContainer[Detection]
    decision: bool
    def __init__(self, index: _Optional[int] = ..., detections: _Optional[_Iterable[_Union[Detection, _Mapping]]] = ..., decision: bool = ...) -> None: ...

class FilterSettings(_message.Message):
    __slots__ = ("particles", "alpha", "beta", "seed", "decision_interval", "reward_mode", "subgoal_weights", "completion_threshold", "epsilon", "trace_length", "unobserved_motion", "motion", "likelihood", "switch_rate", "evidence_scale", "outlier_rate", "initial_status_error", "moving_switch_rate", "motion_threshold")
    PARTICLES_FIELD_NUMBER: _ClassVar[int]
    ALPHA_FIELD_NUMBER: _ClassVar[int]
    BETA_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    DECISION_INTERVAL_FIELD_NUMBER: _ClassVar[int]
    REWARD_MODE_FIELD_NUMBER: _ClassVar[int]
    SUBGOAL_WEIGHTS_FIELD_NUMBER: _ClassVar[int]
    COMPLETION_THRESHOLD_FIELD_NUMBER: _ClassVar[int]
    EPSILON_FIELD_NUMBER: _ClassVar[int]
    TRACE_LENGTH_FIELD_NUMBER: _ClassVar[int]
    UNOBSERVED_MOTION_FIELD_NUMBER: _ClassVar[int]
    MOTION_FIELD_NUMBER: _ClassVar[int]
    LIKELIHOOD_FIELD_NUMBER: _ClassVar[int]
    SWITCH_RATE_FIELD_NUMBER: _ClassVar[int]
    EVIDENCE_SCALE_FIELD_NUMBER: _ClassVar[int]
    OUTLIER_RATE_FIELD_NUMBER: _ClassVar[int]
    INITIAL_STATUS_ERROR_FIELD_NUMBER: _ClassVar[int]
    MOVING_SWITCH_RATE_FIELD_NUMBER: _ClassVar[int]
    MOTION_THRESHOLD_FIELD_NUMBER: _ClassVar[int]
    particles: int
    alpha: float
    beta: float
    seed: int
    decision_interval: int
    reward_mode: RewardMode
    subgoal_weights: _containers.RepeatedScalarFieldContainer[float]
    completion_threshold: float
    epsilon: float
    trace_length: int
    unobserved_motion: UnobservedMotion
    motion: MotionModel
    likelihood: LikelihoodModel
    switch_rate: float
    evidence_scale: float
    outlier_rate: float
    initial_status_error: float
    moving_switch_rate: float
    motion_threshold: float
    def __init__(self, particles: _Optional[int] = ..., alpha: _Optional[float] = ..., beta: _Optional[float] = ..., seed: _Optional[int] = ..., decision_interval: _Optional[int] = ..., reward_mode: _Optional[_Union[RewardMode, str]] = ..., subgoal_weights: _Optional[_Iterable[float]] = ..., completion_threshold: _Optional[float] = ..., epsilon: _Optional[float] = ..., trace_length: _Optional[int] = ..., unobserved_motion: _Optional[_Union[UnobservedMotion, str]] = ..., motion: _Optional[_Union[MotionModel, str]] = ..., likelihood: _Optional[_Union[LikelihoodModel, str]] = ..., switch_rate: _Optional[float] = ..., evidence_scale: _Optional[float] = ..., outlier_rate: _Optional[float] = ..., initial_status_error: _Optional[float] = ..., moving_switch_rate: _Optional[float] = ..., motion_threshold: _Optional[float] = ...) -> None: ...

class SubgoalSpec(_message.Message):
    __slots__ = ("text", "target", "references")
    TEXT_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    REFERENCES_FIELD_NUMBER: _ClassVar[int]
    text: str
    target: str
    references: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, text: _Optional[str] = ..., target: _Optional[str] = ..., references: _Optional[_Iterable[str]] = ...) -> None: ...

class PlanOverrides(_message.Message):
    __slots__ = ("objects", "subgoals", "initial_status", "affordances")
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    SUBGOALS_FIELD_NUMBER: _ClassVar[int]
    INITIAL_STATUS_FIELD_NUMBER: _ClassVar[int]
    AFFORDANCES_FIELD_NUMBER: _ClassVar[int]
    objects: _containers.RepeatedScalarFieldContainer[str]
    subgoals: _containers.RepeatedCompositeFieldContainer[SubgoalSpec]
    initial_status: _containers.RepeatedScalarFieldContainer[bool]
    affordances: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, objects: _Optional[_Iterable[str]] = ..., subgoals: _Optional[_Iterable[_Union[SubgoalSpec, _Mapping]]] = ..., initial_status: _Optional[_Iterable[bool]] = ..., affordances: _Optional[_Iterable[str]] = ...) -> None: ...

class ImageSize(_message.Message):
    __slots__ = ("width", "height")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ...) -> None: ...

class OpenEpisodeRequest(_message.Message):
    __slots__ = ("task", "image", "initial_detections", "filter", "plan", "labels", "vlm_backend", "image_size")
    class LabelsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    TASK_FIELD_NUMBER: _ClassVar[int]
    IMAGE_FIELD_NUMBER: _ClassVar[int]
    INITIAL_DETECTIONS_FIELD_NUMBER: _ClassVar[int]
    FILTER_FIELD_NUMBER: _ClassVar[int]
    PLAN_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    VLM_BACKEND_FIELD_NUMBER: _ClassVar[int]
    IMAGE_SIZE_FIELD_NUMBER: _ClassVar[int]
    task: str
    image: bytes
    initial_detections: _containers.RepeatedCompositeFieldContainer[Detection]
    filter: FilterSettings
    plan: PlanOverrides
    labels: _containers.ScalarMap[str, str]
    vlm_backend: str
    image_size: ImageSize
    def __init__(self, task: _Optional[str] = ..., image: _Optional[bytes] = ..., initial_detections: _Optional[_Iterable[_Union[Detection, _Mapping]]] = ..., filter: _Optional[_Union[FilterSettings, _Mapping]] = ..., plan: _Optional[_Union[PlanOverrides, _Mapping]] = ..., labels: _Optional[_Mapping[str, str]] = ..., vlm_backend: _Optional[str] = ..., image_size: _Optional[_Union[ImageSize, _Mapping]] = ...) -> None: ...

class Subgoal(_message.Message):
    __slots__ = ("text", "target", "references", "initially_satisfied", "affordance")
    TEXT_FIELD_NUMBER: _ClassVar[int]
    TARGET_FIELD_NUMBER: _ClassVar[int]
    REFERENCES_FIELD_NUMBER: _ClassVar[int]
    INITIALLY_SATISFIED_FIELD_NUMBER: _ClassVar[int]
    AFFORDANCE_FIELD_NUMBER: _ClassVar[int]
    text: str
    target: str
    references: _containers.RepeatedScalarFieldContainer[str]
    initially_satisfied: bool
    affordance: str
    def __init__(self, text: _Optional[str] = ..., target: _Optional[str] = ..., references: _Optional[_Iterable[str]] = ..., initially_satisfied: bool = ..., affordance: _Optional[str] = ...) -> None: ...

class Plan(_message.Message):
    __slots__ = ("objects", "subgoals")
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    SUBGOALS_FIELD_NUMBER: _ClassVar[int]
    objects: _containers.RepeatedScalarFieldContainer[str]
    subgoals: _containers.RepeatedCompositeFieldContainer[Subgoal]
    def __init__(self, objects: _Optional[_Iterable[str]] = ..., subgoals: _Optional[_Iterable[_Union[Subgoal, _Mapping]]] = ...) -> None: ...

class StageReport(_message.Message):
    __slots__ = ("stage", "queries", "seconds", "source")
    STAGE_FIELD_NUMBER: _ClassVar[int]
    QUERIES_FIELD_NUMBER: _ClassVar[int]
    SECONDS_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    stage: str
    queries: int
    seconds: float
    source: str
    def __init__(self, stage: _Optional[str] = ..., queries: _Optional[int] = ..., seconds: _Optional[float] = ..., source: _Optional[str] = ...) -> None: ...

class SetupReport(_message.Message):
    __slots__ = ("stages", "queries", "seconds", "cache_hit", "backend", "model", "warnings")
    STAGES_FIELD_NUMBER: _ClassVar[int]
    QUERIES_FIELD_NUMBER: _ClassVar[int]
    SECONDS_FIELD_NUMBER: _ClassVar[int]
    CACHE_HIT_FIELD_NUMBER: _ClassVar[int]
    BACKEND_FIELD_NUMBER: _ClassVar[int]
    MODEL_FIELD_NUMBER: _ClassVar[int]
    WARNINGS_FIELD_NUMBER: _ClassVar[int]
    stages: _containers.RepeatedCompositeFieldContainer[StageReport]
    queries: int
    seconds: float
    cache_hit: bool
    backend: str
    model: str
    warnings: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, stages: _Optional[_Iterable[_Union[StageReport, _Mapping]]] = ..., queries: _Optional[int] = ..., seconds: _Optional[float] = ..., cache_hit: bool = ..., backend: _Optional[str] = ..., model: _Optional[str] = ..., warnings: _Optional[_Iterable[str]] = ...) -> None: ...

class OpenEpisodeResponse(_message.Message):
    __slots__ = ("episode_id", "plan", "setup", "filter", "image_size")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    PLAN_FIELD_NUMBER: _ClassVar[int]
    SETUP_FIELD_NUMBER: _ClassVar[int]
    FILTER_FIELD_NUMBER: _ClassVar[int]
    IMAGE_SIZE_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    plan: Plan
    setup: SetupReport
    filter: FilterSettings
    image_size: ImageSize
    def __init__(self, episode_id: _Optional[str] = ..., plan: _Optional[_Union[Plan, _Mapping]] = ..., setup: _Optional[_Union[SetupReport, _Mapping]] = ..., filter: _Optional[_Union[FilterSettings, _Mapping]] = ..., image_size: _Optional[_Union[ImageSize, _Mapping]] = ...) -> None: ...

class StreamFramesRequest(_message.Message):
    __slots__ = ("episode_id", "frame")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    frame: Frame
    def __init__(self, episode_id: _Optional[str] = ..., frame: _Optional[_Union[Frame, _Mapping]] = ...) -> None: ...

class RewardUpdate(_message.Message):
    __slots__ = ("frame_index", "reward", "h_hat", "delta", "done", "decision")
    FRAME_INDEX_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    H_HAT_FIELD_NUMBER: _ClassVar[int]
    DELTA_FIELD_NUMBER: _ClassVar[int]
    DONE_FIELD_NUMBER: _ClassVar[int]
    DECISION_FIELD_NUMBER: _ClassVar[int]
    frame_index: int
    reward: float
    h_hat: _containers.RepeatedScalarFieldContainer[float]
    delta: _containers.RepeatedScalarFieldContainer[float]
    done: bool
    decision: int
    def __init__(self, frame_index: _Optional[int] = ..., reward: _Optional[float] = ..., h_hat: _Optional[_Iterable[float]] = ..., delta: _Optional[_Iterable[float]] = ..., done: bool = ..., decision: _Optional[int] = ...) -> None: ...

class PushFramesRequest(_message.Message):
    __slots__ = ("episode_id", "frames")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    frames: _containers.RepeatedCompositeFieldContainer[Frame]
    def __init__(self, episode_id: _Optional[str] = ..., frames: _Optional[_Iterable[_Union[Frame, _Mapping]]] = ...) -> None: ...

class PushFramesResponse(_message.Message):
    __slots__ = ("updates", "h_hat", "frames_seen")
    UPDATES_FIELD_NUMBER: _ClassVar[int]
    H_HAT_FIELD_NUMBER: _ClassVar[int]
    FRAMES_SEEN_FIELD_NUMBER: _ClassVar[int]
    updates: _containers.RepeatedCompositeFieldContainer[RewardUpdate]
    h_hat: _containers.RepeatedScalarFieldContainer[float]
    frames_seen: int
    def __init__(self, updates: _Optional[_Iterable[_Union[RewardUpdate, _Mapping]]] = ..., h_hat: _Optional[_Iterable[float]] = ..., frames_seen: _Optional[int] = ...) -> None: ...

class EpisodeFrame(_message.Message):
    __slots__ = ("episode_id", "frame")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    frame: Frame
    def __init__(self, episode_id: _Optional[str] = ..., frame: _Optional[_Union[Frame, _Mapping]] = ...) -> None: ...

class StepBatchRequest(_message.Message):
    __slots__ = ("frames",)
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    frames: _containers.RepeatedCompositeFieldContainer[EpisodeFrame]
    def __init__(self, frames: _Optional[_Iterable[_Union[EpisodeFrame, _Mapping]]] = ...) -> None: ...

class EntryError(_message.Message):
    __slots__ = ("code", "message", "kind")
    CODE_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    KIND_FIELD_NUMBER: _ClassVar[int]
    code: int
    message: str
    kind: str
    def __init__(self, code: _Optional[int] = ..., message: _Optional[str] = ..., kind: _Optional[str] = ...) -> None: ...

class StepResult(_message.Message):
    __slots__ = ("episode_id", "update", "error")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    UPDATE_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    update: RewardUpdate
    error: EntryError
    def __init__(self, episode_id: _Optional[str] = ..., update: _Optional[_Union[RewardUpdate, _Mapping]] = ..., error: _Optional[_Union[EntryError, _Mapping]] = ...) -> None: ...

class StepBatchResponse(_message.Message):
    __slots__ = ("results",)
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[StepResult]
    def __init__(self, results: _Optional[_Iterable[_Union[StepResult, _Mapping]]] = ...) -> None: ...

class OpenEpisodesRequest(_message.Message):
    __slots__ = ("episodes",)
    EPISODES_FIELD_NUMBER: _ClassVar[int]
    episodes: _containers.RepeatedCompositeFieldContainer[OpenEpisodeRequest]
    def __init__(self, episodes: _Optional[_Iterable[_Union[OpenEpisodeRequest, _Mapping]]] = ...) -> None: ...

class OpenResult(_message.Message):
    __slots__ = ("episode", "error")
    EPISODE_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    episode: OpenEpisodeResponse
    error: EntryError
    def __init__(self, episode: _Optional[_Union[OpenEpisodeResponse, _Mapping]] = ..., error: _Optional[_Union[EntryError, _Mapping]] = ...) -> None: ...

class OpenEpisodesResponse(_message.Message):
    __slots__ = ("results",)
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[OpenResult]
    def __init__(self, results: _Optional[_Iterable[_Union[OpenResult, _Mapping]]] = ...) -> None: ...

class RecheckRequest(_message.Message):
    __slots__ = ("episode_id", "image", "detections")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    IMAGE_FIELD_NUMBER: _ClassVar[int]
    DETECTIONS_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    image: bytes
    detections: _containers.RepeatedCompositeFieldContainer[Detection]
    def __init__(self, episode_id: _Optional[str] = ..., image: _Optional[bytes] = ..., detections: _Optional[_Iterable[_Union[Detection, _Mapping]]] = ...) -> None: ...

class RecheckResponse(_message.Message):
    __slots__ = ("changed", "added_objects", "plan", "setup", "previous_subgoal")
    CHANGED_FIELD_NUMBER: _ClassVar[int]
    ADDED_OBJECTS_FIELD_NUMBER: _ClassVar[int]
    PLAN_FIELD_NUMBER: _ClassVar[int]
    SETUP_FIELD_NUMBER: _ClassVar[int]
    PREVIOUS_SUBGOAL_FIELD_NUMBER: _ClassVar[int]
    changed: bool
    added_objects: _containers.RepeatedScalarFieldContainer[str]
    plan: Plan
    setup: SetupReport
    previous_subgoal: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, changed: bool = ..., added_objects: _Optional[_Iterable[str]] = ..., plan: _Optional[_Union[Plan, _Mapping]] = ..., setup: _Optional[_Union[SetupReport, _Mapping]] = ..., previous_subgoal: _Optional[_Iterable[int]] = ...) -> None: ...

class GetEpisodeRequest(_message.Message):
    __slots__ = ("episode_id", "include_trace")
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    INCLUDE_TRACE_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    include_trace: bool
    def __init__(self, episode_id: _Optional[str] = ..., include_trace: bool = ...) -> None: ...

class EpisodeCounters(_message.Message):
    __slots__ = ("frames", "decisions", "degenerate_weights", "unobserved", "affordance_errors", "last_frame_index", "total_reward", "unknown_labels", "duplicate_labels")
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    DECISIONS_FIELD_NUMBER: _ClassVar[int]
    DEGENERATE_WEIGHTS_FIELD_NUMBER: _ClassVar[int]
    UNOBSERVED_FIELD_NUMBER: _ClassVar[int]
    AFFORDANCE_ERRORS_FIELD_NUMBER: _ClassVar[int]
    LAST_FRAME_INDEX_FIELD_NUMBER: _ClassVar[int]
    TOTAL_REWARD_FIELD_NUMBER: _ClassVar[int]
    UNKNOWN_LABELS_FIELD_NUMBER: _ClassVar[int]
    DUPLICATE_LABELS_FIELD_NUMBER: _ClassVar[int]
    frames: int
    decisions: int
    degenerate_weights: int
    unobserved: int
    affordance_errors: int
    last_frame_index: int
    total_reward: float
    unknown_labels: int
    duplicate_labels: int
    def __init__(self, frames: _Optional[int] = ..., decisions: _Optional[int] = ..., degenerate_weights: _Optional[int] = ..., unobserved: _Optional[int] = ..., affordance_errors: _Optional[int] = ..., last_frame_index: _Optional[int] = ..., total_reward: _Optional[float] = ..., unknown_labels: _Optional[int] = ..., duplicate_labels: _Optional[int] = ...) -> None: ...

class TraceRow(_message.Message):
    __slots__ = ("frame_index", "h_hat", "reward")
    FRAME_INDEX_FIELD_NUMBER: _ClassVar[int]
    H_HAT_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    frame_index: int
    h_hat: _containers.RepeatedScalarFieldContainer[float]
    reward: float
    def __init__(self, frame_index: _Optional[int] = ..., h_hat: _Optional[_Iterable[float]] = ..., reward: _Optional[float] = ...) -> None: ...

class GetEpisodeResponse(_message.Message):
    __slots__ = ("episode_id", "task", "plan", "h_hat", "counters", "trace", "trace_off", "filter", "labels", "image_size", "age_seconds", "idle_seconds", "last_evidence")
    class LabelsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    TASK_FIELD_NUMBER: _ClassVar[int]
    PLAN_FIELD_NUMBER: _ClassVar[int]
    H_HAT_FIELD_NUMBER: _ClassVar[int]
    COUNTERS_FIELD_NUMBER: _ClassVar[int]
    TRACE_FIELD_NUMBER: _ClassVar[int]
    TRACE_OFF_FIELD_NUMBER: _ClassVar[int]
    FILTER_FIELD_NUMBER: _ClassVar[int]
    LABELS_FIELD_NUMBER: _ClassVar[int]
    IMAGE_SIZE_FIELD_NUMBER: _ClassVar[int]
    AGE_SECONDS_FIELD_NUMBER: _ClassVar[int]
    IDLE_SECONDS_FIELD_NUMBER: _ClassVar[int]
    LAST_EVIDENCE_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    task: str
    plan: Plan
    h_hat: _containers.RepeatedScalarFieldContainer[float]
    counters: EpisodeCounters
    trace: _containers.RepeatedCompositeFieldContainer[TraceRow]
    trace_off: bool
    filter: FilterSettings
    labels: _containers.ScalarMap[str, str]
    image_size: ImageSize
    age_seconds: float
    idle_seconds: float
    last_evidence: _containers.RepeatedCompositeFieldContainer[SubgoalEvidence]
    def __init__(self, episode_id: _Optional[str] = ..., task: _Optional[str] = ..., plan: _Optional[_Union[Plan, _Mapping]] = ..., h_hat: _Optional[_Iterable[float]] = ..., counters: _Optional[_Union[EpisodeCounters, _Mapping]] = ..., trace: _Optional[_Iterable[_Union[TraceRow, _Mapping]]] = ..., trace_off: bool = ..., filter: _Optional[_Union[FilterSettings, _Mapping]] = ..., labels: _Optional[_Mapping[str, str]] = ..., image_size: _Optional[_Union[ImageSize, _Mapping]] = ..., age_seconds: _Optional[float] = ..., idle_seconds: _Optional[float] = ..., last_evidence: _Optional[_Iterable[_Union[SubgoalEvidence, _Mapping]]] = ...) -> None: ...

class SubgoalEvidence(_message.Message):
    __slots__ = ("observed", "d0", "d1")
    OBSERVED_FIELD_NUMBER: _ClassVar[int]
    D0_FIELD_NUMBER: _ClassVar[int]
    D1_FIELD_NUMBER: _ClassVar[int]
    observed: bool
    d0: float
    d1: float
    def __init__(self, observed: bool = ..., d0: _Optional[float] = ..., d1: _Optional[float] = ...) -> None: ...

class CloseEpisodeRequest(_message.Message):
    __slots__ = ("episode_id",)
    EPISODE_ID_FIELD_NUMBER: _ClassVar[int]
    episode_id: str
    def __init__(self, episode_id: _Optional[str] = ...) -> None: ...

class EpisodeSummary(_message.Message):
    __slots__ = ("total_reward", "final_h_hat", "frames", "decisions", "done", "counters", "duration_seconds")
    TOTAL_REWARD_FIELD_NUMBER: _ClassVar[int]
    FINAL_H_HAT_FIELD_NUMBER: _ClassVar[int]
    FRAMES_FIELD_NUMBER: _ClassVar[int]
    DECISIONS_FIELD_NUMBER: _ClassVar[int]
    DONE_FIELD_NUMBER: _ClassVar[int]
    COUNTERS_FIELD_NUMBER: _ClassVar[int]
    DURATION_SECONDS_FIELD_NUMBER: _ClassVar[int]
    total_reward: float
    final_h_hat: _containers.RepeatedScalarFieldContainer[float]
    frames: int
    decisions: int
    done: bool
    counters: EpisodeCounters
    duration_seconds: float
    def __init__(self, total_reward: _Optional[float] = ..., final_h_hat: _Optional[_Iterable[float]] = ..., frames: _Optional[int] = ..., decisions: _Optional[int] = ..., done: bool = ..., counters: _Optional[_Union[EpisodeCounters, _Mapping]] = ..., duration_seconds: _Optional[float] = ...) -> None: ...

class CloseEpisodeResponse(_message.Message):
    __slots__ = ("summary",)
    SUMMARY_FIELD_NUMBER: _ClassVar[int]
    summary: EpisodeSummary
    def __init__(self, summary: _Optional[_Union[EpisodeSummary, _Mapping]] = ...) -> None: ...
