"""Typed payloads of the handd API and its stream.

Each dataclass mirrors one JSON Schema: the payloads of the stream in
``api/schemas/`` (the estimate, the hand's status, a job record, the joints,
raw and sim_truth payloads, every server message) and a few bodies of
``openapi.yaml`` (health, the trace and calibration job results). A field
without a default is one the schema requires; ``X | None`` is a field the
schema lets be ``null``. The package's tests hold the fields to the schemas.

Parsing (:func:`from_dict`) keeps keys it does not know, from a newer
daemon, in each object's ``extra`` dict instead of failing, and fills a
missing optional key with its default. Units are SI throughout (m, rad, N,
s, V); vectors are ``[x, y, z]`` lists.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Union

__all__ = [
    "Quat", "Pose", "Health", "BusHealth", "FingerStatus", "ActuatorStatus", "Hand",
    "HandStatus", "ContactPoint", "Quality", "Estimate", "JobError", "Job", "Joints",
    "RawReading", "SimContact", "SimTruth", "Hello", "Subscribed", "Unsubscribed", "Ok",
    "ErrorMessage", "Dropped", "EstimateMessage", "JointsMessage", "RawMessage",
    "SimTruthMessage", "StatusMessage", "JobMessage", "UnknownMessage", "DataMessage",
    "StreamMessage", "ShapeFit", "TraceResult", "CalibrationResult", "from_dict",
    "parse_message", "schema_fields",
]


def _extra() -> Any:
    """The field that keeps unknown keys (not part of any schema)."""
    return field(default_factory=dict, repr=False, compare=False, metadata={"extra": True})


# ---- geometry (api/schemas/common.json) ----

@dataclass
class Quat:
    """A unit quaternion, ROS / Foxglove order."""
    x: float
    y: float
    z: float
    w: float
    extra: dict[str, Any] = _extra()


@dataclass
class Pose:
    """A rigid transform: ``position`` (m) and ``orientation``."""
    position: list[float]
    orientation: Quat
    extra: dict[str, Any] = _extra()


# ---- GET /v1/health (openapi.yaml Health) ----

@dataclass
class Health:
    status: str
    version: str
    uptime_s: float
    source: str
    extra: dict[str, Any] = _extra()


# ---- the hand: GET /v1/hand and the status topic (payload/status.json) ----

@dataclass
class BusHealth:
    frames: int
    error_frames: int
    undecodable: int
    unknown_id: int
    sync_gaps: int
    silent: bool
    silent_events: int
    recoveries: int
    bus_off_events: int
    error: str | None
    ended: bool
    extra: dict[str, Any] = _extra()


@dataclass
class FingerStatus:
    index: int
    name: str
    link_health: float
    frames: int
    gaps: int
    stale: bool
    stale_events: int
    calibrations: list[int | None]
    contact: bool
    stuck_sensors: list[int]
    extra: dict[str, Any] = _extra()


@dataclass
class ActuatorStatus:
    position: float
    current: float
    temperature: float
    state: str
    faults: list[str]
    extra: dict[str, Any] = _extra()


@dataclass
class Hand:
    """The host's view of the hand (``state``: ``disabled``, ``enabled``,
    ``estopped``, ``fault`` or ``unknown``)."""
    state: str
    fault: str | None
    enabled: bool
    source: str
    bus: BusHealth
    fingers: list[FingerStatus]
    actuator: ActuatorStatus | None
    hand_pose: Pose
    hand_pose_age_s: float | None
    sample_rate_hz: float
    extra: dict[str, Any] = _extra()


HandStatus = Hand


# ---- the estimate (payload/estimate.json) ----

@dataclass
class ContactPoint:
    """Where the contact is: ``source`` ``tip``, ``live`` or ``job``."""
    link: str
    face: str | None
    source: str
    point_link: list[float]
    point_world: list[float]
    uncertainty_m: float | None
    readings: int
    extra: dict[str, Any] = _extra()


@dataclass
class Quality:
    calibration_missing: bool
    stale: bool
    single_contact_consistent: bool | None
    out_of_range: list[bool]
    pose_age_s: float | None
    pose_extrapolated: bool
    stuck_sensors: list[int]
    extra: dict[str, Any] = _extra()


@dataclass
class Estimate:
    """One finger's estimate at one sample (``contact``: ``none`` or
    ``contact``; ``force`` world, N)."""
    t: float
    seq: int
    finger: int
    sync: int
    joints: list[list[float]]
    volts: list[float]
    contact: str
    contact_point: ContactPoint | None
    force: list[float] | None
    force_magnitude: float | None
    unobservable: list[float] | None
    quality: Quality
    age_s: float
    extra: dict[str, Any] = _extra()


# ---- a job record (payload/job.json) ----

@dataclass
class JobError:
    code: str
    message: str
    extra: dict[str, Any] = _extra()


@dataclass
class Job:
    """A job record (``status``: ``queued``, ``running``, ``succeeded``,
    ``failed`` or ``cancelled``); ``result`` is the kind's result object."""
    id: int
    kind: str
    status: str
    params: dict[str, Any]
    progress: float
    message: str | None
    result: dict[str, Any] | None
    error: JobError | None
    created_at: float
    started_at: float | None
    finished_at: float | None
    extra: dict[str, Any] = _extra()

    @property
    def finished(self) -> bool:
        return self.status in ("succeeded", "failed", "cancelled")


# ---- the other per-sample payloads ----

@dataclass
class Joints:
    finger: int
    sync: int
    joints: list[list[float]]
    extra: dict[str, Any] = _extra()


@dataclass
class RawReading:
    finger: int
    sync: int
    counts: list[int]
    volts: list[float]
    extra: dict[str, Any] = _extra()


@dataclass
class SimContact:
    link: str
    face: str
    point: list[float]
    force: list[float]
    extra: dict[str, Any] = _extra()


@dataclass
class SimTruth:
    t: float
    sync: int
    finger: int
    hand_pose: Pose
    joints: list[list[float]]
    contacts: list[SimContact]
    extra: dict[str, Any] = _extra()


# ---- server messages of /v1/stream (api/schemas/server/) ----

@dataclass
class Hello:
    op: str
    version: str
    topics: list[str]
    fingers: int
    rate_hz: float
    extra: dict[str, Any] = _extra()


@dataclass
class Subscribed:
    op: str
    topics: list[str]
    fingers: list[int]
    rate_hz: float
    id: Any = None
    extra: dict[str, Any] = _extra()


@dataclass
class Unsubscribed:
    op: str
    topics: list[str]
    id: Any = None
    extra: dict[str, Any] = _extra()


@dataclass
class Ok:
    op: str
    request: str
    data: dict[str, Any]
    id: Any = None
    extra: dict[str, Any] = _extra()


@dataclass
class ErrorMessage:
    op: str
    request: str | None
    code: str
    message: str
    id: Any = None
    extra: dict[str, Any] = _extra()


@dataclass
class Dropped:
    """``count`` messages of ``topic`` (and ``finger``) were skipped because
    the client fell behind."""
    op: str
    topic: str
    count: int
    finger: int | None = None
    extra: dict[str, Any] = _extra()


@dataclass
class EstimateMessage:
    topic: str
    finger: int
    seq: int
    t: float
    data: Estimate
    extra: dict[str, Any] = _extra()


@dataclass
class JointsMessage:
    topic: str
    finger: int
    seq: int
    t: float
    data: Joints
    extra: dict[str, Any] = _extra()


@dataclass
class RawMessage:
    topic: str
    finger: int
    seq: int
    t: float
    data: RawReading
    extra: dict[str, Any] = _extra()


@dataclass
class SimTruthMessage:
    topic: str
    finger: int
    seq: int
    t: float
    data: SimTruth
    extra: dict[str, Any] = _extra()


@dataclass
class StatusMessage:
    topic: str
    seq: int
    t: float
    data: Hand
    extra: dict[str, Any] = _extra()


@dataclass
class JobMessage:
    topic: str
    seq: int
    t: float
    data: Job
    extra: dict[str, Any] = _extra()


@dataclass
class UnknownMessage:
    """A message this client does not know (a newer daemon's topic or op),
    kept as it came."""
    raw: dict[str, Any]

    @property
    def topic(self) -> str | None:
        return self.raw.get("topic")

    @property
    def op(self) -> str | None:
        return self.raw.get("op")


DataMessage = Union[EstimateMessage, JointsMessage, RawMessage, SimTruthMessage,
                    StatusMessage, JobMessage]
StreamMessage = Union[DataMessage, Hello, Subscribed, Unsubscribed, Ok, ErrorMessage,
                      Dropped, UnknownMessage]


# ---- job results (openapi.yaml) ----

@dataclass
class ShapeFit:
    """A fitted circle or cylinder, world frame, m (and mm copies)."""
    center: list[float]
    axis: list[float]
    radius: float
    rms_residual: float
    diameter: float
    max_abs_residual: float
    radius_mm: float
    diameter_mm: float
    rms_residual_mm: float
    n_points: int
    extra: dict[str, Any] = _extra()


@dataclass
class TraceResult:
    """The result of a trace job (openapi.yaml TraceJobResult): the traced
    surface ``points`` (world, m), the circle ``fit`` about the guessed axis
    and the free ``cylinder_fit``."""
    points: list[list[float]]
    fit: ShapeFit
    cylinder_fit: ShapeFit | None
    diameter: float
    diameter_mm: float
    n_samples: int
    n_contacts: int
    probed_radius: float
    extra: dict[str, Any] = _extra()


@dataclass
class CalibrationResult:
    """The result of a calibration job (openapi.yaml CalibrationJobResult);
    ``report`` is the compute/calibration answer (``per_axis`` errors, ...)."""
    calibration_id: int
    activated: bool
    report: dict[str, Any]
    extra: dict[str, Any] = _extra()


# ---- parsing ----

def schema_fields(cls: type) -> list[dataclasses.Field]:
    """The fields of a payload class that stand for schema properties (all
    but ``extra``)."""
    return [f for f in dataclasses.fields(cls) if not f.metadata.get("extra")]


@functools.lru_cache(maxsize=None)
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_union(tp: Any) -> bool:
    return typing.get_origin(tp) is Union or isinstance(tp, types.UnionType)


def _convert(tp: Any, value: Any, where: str) -> Any:
    if value is None or tp is Any:
        return value
    if _is_union(tp):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(args[0], value, where) if len(args) == 1 else value
    origin = typing.get_origin(tp)
    if origin is list:
        if not isinstance(value, list):
            raise ValueError(f"{where}: expected a list, got {type(value).__name__}")
        (item,) = typing.get_args(tp) or (Any,)
        return [_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


T = typing.TypeVar("T")


def from_dict(cls: type[T], data: Any, where: str | None = None) -> T:
    """Builds a payload dataclass from decoded JSON. Unknown keys go to
    ``extra``; a missing key the schema requires raises ``ValueError``."""
    where = where or cls.__name__
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected an object, got {type(data).__name__}")
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    names = set()
    for f in schema_fields(cls):
        names.add(f.name)
        if f.name in data:
            kwargs[f.name] = _convert(hints[f.name], data[f.name], f"{where}.{f.name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ValueError(f"{where}: missing required key {f.name!r}")
    extra = {k: v for k, v in data.items() if k not in names}
    return cls(**kwargs, extra=extra)  # type: ignore[call-arg]


_OPS: dict[str, type] = {
    "hello": Hello,
    "subscribed": Subscribed,
    "unsubscribed": Unsubscribed,
    "ok": Ok,
    "error": ErrorMessage,
    "dropped": Dropped,
}

_TOPICS: dict[str, type] = {
    "estimate": EstimateMessage,
    "joints": JointsMessage,
    "raw": RawMessage,
    "sim_truth": SimTruthMessage,
    "status": StatusMessage,
    "job": JobMessage,
}


def parse_message(value: Any) -> StreamMessage:
    """One server message of ``/v1/stream`` (a decoded JSON object) as its
    dataclass; a message of an unknown op or topic as :class:`UnknownMessage`."""
    if not isinstance(value, dict):
        raise ValueError(f"stream message: expected an object, got {type(value).__name__}")
    if "op" in value:
        cls = _OPS.get(value["op"])
    else:
        cls = _TOPICS.get(value.get("topic"))  # type: ignore[arg-type]
    if cls is None:
        return UnknownMessage(value)
    return from_dict(cls, value, cls.__name__)
