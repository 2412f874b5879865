"""HTTP clients of the handd API: :class:`Client` (blocking) and
:class:`AsyncClient` (asyncio), the same methods on both.

Every error answer raises a :class:`~handd_client.errors.HanddError`
subclass carrying the API's ``code``; job methods submit the job, poll it
(which renews a motion job's lease) until it ends, and return its result,
raising :class:`~handd_client.errors.JobFailed` when it fails.
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
import urllib.parse
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import httpx

from .errors import JobCancelled, JobFailed, JobTimeout, ProtocolError, error_from_body
from .models import (
    CalibrationResult, Estimate, Hand, Health, Job, Pose, TraceResult, from_dict,
)
from .stream import AsyncStream, Stream

__all__ = ["Client", "AsyncClient", "cylinder", "to_json", "stream_url"]

DEFAULT_URL = "http://127.0.0.1:7400"


def to_json(value: Any) -> Any:
    """Plain JSON of a value that may hold payload dataclasses (their
    ``extra`` keys included), for request bodies."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            if f.metadata.get("extra"):
                out.update({k: to_json(x) for k, x in v.items()})
            else:
                out[f.name] = to_json(v)
        return out
    if isinstance(value, Mapping):
        return {k: to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    return value


def _body(**fields: Any) -> dict[str, Any]:
    """A request body without the keys left ``None`` (the daemon's defaults
    apply to those)."""
    return {k: to_json(v) for k, v in fields.items() if v is not None}


def _normalize(base_url: str) -> str:
    if "://" not in base_url:
        base_url = "http://" + base_url
    return base_url.rstrip("/")


def stream_url(base_url: str) -> str:
    """The WebSocket URL of ``/v1/stream`` for the daemon at ``base_url``."""
    u = urllib.parse.urlsplit(_normalize(base_url))
    scheme = "wss" if u.scheme in ("https", "wss") else "ws"
    return urllib.parse.urlunsplit((scheme, u.netloc, u.path.rstrip("/") + "/v1/stream", "", ""))


def cylinder(center: Sequence[float], axis: Sequence[float], radius: float) -> dict[str, Any]:
    """A trace job's target: a guessed cylinder (world, m)."""
    return {"kind": "cylinder", "center": list(center), "axis": list(axis), "radius": radius}


# ---- request bodies, shared by both clients ----

def _calibration_job(finger: int, joint: int, duration_s: float | None, activate: bool | None,
                     features: Any, lease_s: float | None) -> dict[str, Any]:
    return _body(kind="calibration", finger=finger, joint=joint, duration_s=duration_s,
                 features=features, activate=activate, lease_s=lease_s)


def _trace_job(finger: int, target: Mapping[str, Any], passes: int | None, depth: float | None,
               speed: float | None, sweep: float | None, thresholds: Sequence[float] | None,
               lease_s: float | None) -> dict[str, Any]:
    target = dict(target)
    target.setdefault("kind", "cylinder")
    return _body(kind="trace", finger=finger, target=target, passes=passes, depth=depth,
                 speed=speed, sweep=sweep, thresholds=thresholds, lease_s=lease_s)


def _localize_job(finger: int, point: Sequence[float], direction: Sequence[float],
                  perturbations: int | None, tilt: float | None, faces: Sequence[str] | None,
                  lease_s: float | None) -> dict[str, Any]:
    return _body(kind="localize", finger=finger,
                 approach={"point": list(point), "direction": list(direction)},
                 perturbations=perturbations, tilt=tilt, faces=faces, lease_s=lease_s)


def _job_params(status: str | None, kind: str | None, limit: int | None) -> dict[str, Any]:
    return {k: v for k, v in (("status", status), ("kind", kind), ("limit", limit)) if v is not None}


def _estimates(value: Any) -> list[Estimate | None]:
    return [None if e is None else from_dict(Estimate, e) for e in value["estimates"]]


def _finished(job: Job) -> Job | None:
    """The job when it ended well; raises when it ended otherwise; ``None``
    while it runs."""
    if job.status == "succeeded":
        return job
    if job.status == "failed":
        raise JobFailed(job)
    if job.status == "cancelled":
        raise JobCancelled(job)
    return None


class _Common:
    def __init__(self, base_url: str, token: str | None):
        self.base_url = _normalize(base_url)
        self.token = token

    def _headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"} if self.token else {}

    @staticmethod
    def _decode(r: httpx.Response) -> Any:
        if r.status_code >= 400:
            raise error_from_body(r.status_code, r.content, r.headers)
        if not r.content:
            return None
        if "json" not in r.headers.get("content-type", "json"):
            return r.text
        try:
            return r.json()
        except ValueError as e:
            raise ProtocolError(f"{r.request.method} {r.request.url.path}: the answer is not JSON: {e}") from None

    def astream(self, topics: str | Iterable[str] = ("estimate",), fingers: Sequence[int] | None = None,
                rate_hz: float | None = None, *, include_dropped: bool = False,
                open_timeout: float | None = 10) -> AsyncStream:
        """The live messages of ``topics`` as an async iterator: ``async with
        client.astream(["estimate"], fingers=[0], rate_hz=100) as s: async
        for m in s: ...``."""
        return AsyncStream(stream_url(self.base_url), self.token, topics, fingers, rate_hz,
                           include_dropped=include_dropped, open_timeout=open_timeout)


class Client(_Common):
    """A blocking client of the daemon at ``base_url`` (default
    http://127.0.0.1:7400), with its ``token`` when it has one.

    ``timeout`` is each HTTP request's (s); ``transport`` an httpx transport
    to use instead of the network (tests). Use it in a ``with`` block or
    call :meth:`close`.
    """

    def __init__(self, base_url: str = DEFAULT_URL, token: str | None = None, *,
                 timeout: float = 60.0, transport: httpx.BaseTransport | None = None):
        super().__init__(base_url, token)
        self._http = httpx.Client(base_url=self.base_url, headers=self._headers(),
                                  timeout=timeout, transport=transport)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, method: str, path: str, *, json: Any = None,
                params: Mapping[str, Any] | None = None) -> Any:
        """One request; the decoded JSON answer, or a raised ``HanddError``."""
        return self._decode(self._http.request(method, path, json=json, params=params))

    # ---- meta and the hand ----
    def health(self) -> Health:
        return from_dict(Health, self.request("GET", "/v1/health"))

    def hand(self) -> Hand:
        return from_dict(Hand, self.request("GET", "/v1/hand"))

    def enable(self) -> Hand:
        return from_dict(Hand, self.request("POST", "/v1/hand/enable"))

    def disable(self) -> Hand:
        return from_dict(Hand, self.request("POST", "/v1/hand/disable"))

    def estop(self) -> Hand:
        return from_dict(Hand, self.request("POST", "/v1/hand/estop"))

    def recover(self) -> Hand:
        return from_dict(Hand, self.request("POST", "/v1/hand/recover"))

    def set_pose(self, pose: Pose | Mapping[str, Any], t: float | None = None) -> Pose:
        """``PUT /v1/hand/pose`` (real arms; refused in simulation)."""
        body = to_json(pose)
        if t is not None:
            body["t"] = t
        return from_dict(Pose, self.request("PUT", "/v1/hand/pose", json=body)["hand_pose"])

    def model(self) -> dict[str, Any]:
        return self.request("GET", "/v1/model")

    def calibrations(self) -> list[dict[str, Any]]:
        return self.request("GET", "/v1/calibrations")["calibrations"]

    def calibration(self, calibration_id: int) -> dict[str, Any]:
        return self.request("GET", f"/v1/calibrations/{int(calibration_id)}")

    def activate_calibration(self, calibration_id: int) -> dict[str, Any]:
        return self.request("POST", f"/v1/calibrations/{int(calibration_id)}/activate")

    def estimates(self) -> list[Estimate | None]:
        """``GET /v1/estimates/latest``: one estimate per finger, ``None``
        for a finger without one yet."""
        return _estimates(self.request("GET", "/v1/estimates/latest"))

    # ---- jobs ----
    def submit_job(self, request: Mapping[str, Any]) -> int:
        """``POST /v1/jobs``; the new job's id."""
        return int(self.request("POST", "/v1/jobs", json=to_json(request))["id"])

    def job(self, job_id: int) -> Job:
        """``GET /v1/jobs/{id}`` (renews a motion job's lease)."""
        return from_dict(Job, self.request("GET", f"/v1/jobs/{int(job_id)}"))

    def jobs(self, status: str | None = None, kind: str | None = None,
             limit: int | None = None) -> list[Job]:
        value = self.request("GET", "/v1/jobs", params=_job_params(status, kind, limit))
        return [from_dict(Job, j) for j in value["jobs"]]

    def cancel_job(self, job_id: int) -> Job:
        return from_dict(Job, self.request("POST", f"/v1/jobs/{int(job_id)}/cancel"))

    def renew_job(self, job_id: int) -> Job:
        return from_dict(Job, self.request("POST", f"/v1/jobs/{int(job_id)}/renew"))

    def wait_job(self, job_id: int, timeout: float | None = None, poll_s: float = 0.25) -> Job:
        """Polls the job until it ends; the job when it succeeded. Raises
        ``JobFailed`` (the job's error code) or ``JobCancelled``; on
        ``timeout`` (s) or an interrupt, cancels the job and raises."""
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while True:
                done = _finished(self.job(job_id))
                if done is not None:
                    return done
                if deadline is not None and time.monotonic() > deadline:
                    raise JobTimeout(job_id, timeout or 0.0)
                time.sleep(poll_s)
        except (JobTimeout, KeyboardInterrupt):
            try:
                self.cancel_job(job_id)
            except Exception:
                pass
            raise

    def run_job(self, request: Mapping[str, Any], timeout: float | None = None) -> Job:
        """Submits a job and waits for it (:meth:`wait_job`)."""
        return self.wait_job(self.submit_job(request), timeout)

    def calibrate(self, finger: int, joint: int, duration_s: float = 10, activate: bool = True, *,
                  features: Any = None, lease_s: float | None = None,
                  timeout: float | None = None) -> CalibrationResult:
        """A calibration job of one joint; its result (the stored
        calibration's id and the fit's report)."""
        job = self.run_job(_calibration_job(finger, joint, duration_s, activate, features, lease_s),
                           timeout)
        return from_dict(CalibrationResult, job.result)

    def tare(self, finger: int | None = None, duration_s: float | None = None, *,
             timeout: float | None = None) -> dict[str, Any]:
        """A tare job (every finger when ``finger`` is ``None``); its result."""
        return self.run_job(_body(kind="tare", finger=finger, duration_s=duration_s), timeout).result

    def trace(self, finger: int, target: Mapping[str, Any], *, passes: int | None = None,
              depth: float | None = None, speed: float | None = None, sweep: float | None = None,
              thresholds: Sequence[float] | None = None, lease_s: float | None = None,
              timeout: float | None = None) -> TraceResult:
        """A trace job around ``target`` (see :func:`cylinder`); its result:
        the traced points and the fits. ``None`` parameters take the
        daemon's defaults."""
        job = self.run_job(_trace_job(finger, target, passes, depth, speed, sweep, thresholds,
                                      lease_s), timeout)
        return from_dict(TraceResult, job.result)

    def localize(self, finger: int, point: Sequence[float], direction: Sequence[float], *,
                 perturbations: int | None = None, tilt: float | None = None,
                 faces: Sequence[str] | None = None, lease_s: float | None = None,
                 timeout: float | None = None) -> dict[str, Any]:
        """A localize job approaching ``point`` along ``direction`` (world);
        its result (``candidates``, ``best``, ``readings``, ``held``)."""
        return self.run_job(_localize_job(finger, point, direction, perturbations, tilt, faces,
                                          lease_s), timeout).result

    def grasp(self, *, speed: float | None = None, current_max: float | None = None,
              position_max: float | None = None, hold_s: float | None = None,
              lease_s: float | None = None, timeout: float | None = None) -> dict[str, Any]:
        """A grasp job; its result (``reason``, ``contacts``, ...)."""
        return self.run_job(_body(kind="grasp", speed=speed, current_max=current_max,
                                  position_max=position_max, hold_s=hold_s, lease_s=lease_s),
                            timeout).result

    # ---- stateless computations ----
    def compute_calibration(self, samples: Sequence[Any], truth: Sequence[Any], **options: Any) -> dict[str, Any]:
        """``POST /v1/compute/calibration``: ``samples`` ``[{t, v}]``,
        ``truth`` ``[{t, angles}]``; ``options`` are the other keys
        (``rest``, ``features``, ``sync``, ...)."""
        return self.request("POST", "/v1/compute/calibration",
                            json=_body(samples=samples, truth=truth, **options))

    def compute_force(self, finger: int, joints: Sequence[Sequence[float]], contact: Mapping[str, Any],
                      **options: Any) -> dict[str, Any]:
        """``POST /v1/compute/force``: ``contact`` ``{link, point}``;
        ``options`` ``hand_pose``, ``model``."""
        return self.request("POST", "/v1/compute/force",
                            json=_body(finger=finger, joints=joints, contact=contact, **options))

    def compute_localize(self, finger: int, readings: Sequence[Any], **options: Any) -> dict[str, Any]:
        """``POST /v1/compute/localize``: ``readings`` ``[{hand_pose,
        joints}]``; ``options`` ``faces``, ``method``, ``model``, ..."""
        return self.request("POST", "/v1/compute/localize",
                            json=_body(finger=finger, readings=readings, **options))

    def compute_trace(self, finger: int, samples: Sequence[Any], **options: Any) -> dict[str, Any]:
        """``POST /v1/compute/trace``: ``samples`` ``[{t, hand_pose,
        joints}]``; ``options`` ``window``, ``thresholds``, ``fit``,
        ``axis``, ..."""
        return self.request("POST", "/v1/compute/trace",
                            json=_body(finger=finger, samples=samples, **options))

    # ---- the stream ----
    def stream(self, topics: str | Iterable[str] = ("estimate",), fingers: Sequence[int] | None = None,
               rate_hz: float | None = None, *, include_dropped: bool = False,
               open_timeout: float | None = 10, recv_timeout: float | None = None) -> Stream:
        """The live messages of ``topics`` over ``/v1/stream``, as a
        blocking iterator (connected, subscribed): ``with
        client.stream(["estimate"], fingers=[0], rate_hz=100) as s: for m in
        s: ...``. ``fingers`` ``None`` means all, ``rate_hz`` ``None`` the
        full 1 kHz."""
        return Stream(stream_url(self.base_url), self.token, topics, fingers, rate_hz,
                      include_dropped=include_dropped, open_timeout=open_timeout,
                      recv_timeout=recv_timeout)


class AsyncClient(_Common):
    """The asyncio twin of :class:`Client`: the same methods, awaited."""

    def __init__(self, base_url: str = DEFAULT_URL, token: str | None = None, *,
                 timeout: float = 60.0, transport: httpx.AsyncBaseTransport | None = None):
        super().__init__(base_url, token)
        self._http = httpx.AsyncClient(base_url=self.base_url, headers=self._headers(),
                                       timeout=timeout, transport=transport)

    async def aclose(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> AsyncClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def request(self, method: str, path: str, *, json: Any = None,
                      params: Mapping[str, Any] | None = None) -> Any:
        return self._decode(await self._http.request(method, path, json=json, params=params))

    async def health(self) -> Health:
        return from_dict(Health, await self.request("GET", "/v1/health"))

    async def hand(self) -> Hand:
        return from_dict(Hand, await self.request("GET", "/v1/hand"))

    async def enable(self) -> Hand:
        return from_dict(Hand, await self.request("POST", "/v1/hand/enable"))

    async def disable(self) -> Hand:
        return from_dict(Hand, await self.request("POST", "/v1/hand/disable"))

    async def estop(self) -> Hand:
        return from_dict(Hand, await self.request("POST", "/v1/hand/estop"))

    async def recover(self) -> Hand:
        return from_dict(Hand, await self.request("POST", "/v1/hand/recover"))

    async def set_pose(self, pose: Pose | Mapping[str, Any], t: float | None = None) -> Pose:
        body = to_json(pose)
        if t is not None:
            body["t"] = t
        return from_dict(Pose, (await self.request("PUT", "/v1/hand/pose", json=body))["hand_pose"])

    async def model(self) -> dict[str, Any]:
        return await self.request("GET", "/v1/model")

    async def calibrations(self) -> list[dict[str, Any]]:
        return (await self.request("GET", "/v1/calibrations"))["calibrations"]

    async def calibration(self, calibration_id: int) -> dict[str, Any]:
        return await self.request("GET", f"/v1/calibrations/{int(calibration_id)}")

    async def activate_calibration(self, calibration_id: int) -> dict[str, Any]:
        return await self.request("POST", f"/v1/calibrations/{int(calibration_id)}/activate")

    async def estimates(self) -> list[Estimate | None]:
        return _estimates(await self.request("GET", "/v1/estimates/latest"))

    async def submit_job(self, request: Mapping[str, Any]) -> int:
        return int((await self.request("POST", "/v1/jobs", json=to_json(request)))["id"])

    async def job(self, job_id: int) -> Job:
        return from_dict(Job, await self.request("GET", f"/v1/jobs/{int(job_id)}"))

    async def jobs(self, status: str | None = None, kind: str | None = None,
                   limit: int | None = None) -> list[Job]:
        value = await self.request("GET", "/v1/jobs", params=_job_params(status, kind, limit))
        return [from_dict(Job, j) for j in value["jobs"]]

    async def cancel_job(self, job_id: int) -> Job:
        return from_dict(Job, await self.request("POST", f"/v1/jobs/{int(job_id)}/cancel"))

    async def renew_job(self, job_id: int) -> Job:
        return from_dict(Job, await self.request("POST", f"/v1/jobs/{int(job_id)}/renew"))

    async def wait_job(self, job_id: int, timeout: float | None = None, poll_s: float = 0.25) -> Job:
        deadline = None if timeout is None else time.monotonic() + timeout
        try:
            while True:
                done = _finished(await self.job(job_id))
                if done is not None:
                    return done
                if deadline is not None and time.monotonic() > deadline:
                    raise JobTimeout(job_id, timeout or 0.0)
                await asyncio.sleep(poll_s)
        except (JobTimeout, KeyboardInterrupt, asyncio.CancelledError):
            try:
                await self.cancel_job(job_id)
            except Exception:
                pass
            raise

    async def run_job(self, request: Mapping[str, Any], timeout: float | None = None) -> Job:
        return await self.wait_job(await self.submit_job(request), timeout)

    async def calibrate(self, finger: int, joint: int, duration_s: float = 10, activate: bool = True, *,
                        features: Any = None, lease_s: float | None = None,
                        timeout: float | None = None) -> CalibrationResult:
        job = await self.run_job(_calibration_job(finger, joint, duration_s, activate, features,
                                                  lease_s), timeout)
        return from_dict(CalibrationResult, job.result)

    async def tare(self, finger: int | None = None, duration_s: float | None = None, *,
                   timeout: float | None = None) -> dict[str, Any]:
        return (await self.run_job(_body(kind="tare", finger=finger, duration_s=duration_s),
                                   timeout)).result

    async def trace(self, finger: int, target: Mapping[str, Any], *, passes: int | None = None,
                    depth: float | None = None, speed: float | None = None,
                    sweep: float | None = None, thresholds: Sequence[float] | None = None,
                    lease_s: float | None = None, timeout: float | None = None) -> TraceResult:
        job = await self.run_job(_trace_job(finger, target, passes, depth, speed, sweep,
                                            thresholds, lease_s), timeout)
        return from_dict(TraceResult, job.result)

    async def localize(self, finger: int, point: Sequence[float], direction: Sequence[float], *,
                       perturbations: int | None = None, tilt: float | None = None,
                       faces: Sequence[str] | None = None, lease_s: float | None = None,
                       timeout: float | None = None) -> dict[str, Any]:
        return (await self.run_job(_localize_job(finger, point, direction, perturbations, tilt,
                                                 faces, lease_s), timeout)).result

    async def grasp(self, *, speed: float | None = None, current_max: float | None = None,
                    position_max: float | None = None, hold_s: float | None = None,
                    lease_s: float | None = None, timeout: float | None = None) -> dict[str, Any]:
        return (await self.run_job(_body(kind="grasp", speed=speed, current_max=current_max,
                                         position_max=position_max, hold_s=hold_s,
                                         lease_s=lease_s), timeout)).result

    async def compute_calibration(self, samples: Sequence[Any], truth: Sequence[Any], **options: Any) -> dict[str, Any]:
        return await self.request("POST", "/v1/compute/calibration",
                                  json=_body(samples=samples, truth=truth, **options))

    async def compute_force(self, finger: int, joints: Sequence[Sequence[float]],
                            contact: Mapping[str, Any], **options: Any) -> dict[str, Any]:
        return await self.request("POST", "/v1/compute/force",
                                  json=_body(finger=finger, joints=joints, contact=contact, **options))

    async def compute_localize(self, finger: int, readings: Sequence[Any], **options: Any) -> dict[str, Any]:
        return await self.request("POST", "/v1/compute/localize",
                                  json=_body(finger=finger, readings=readings, **options))

    async def compute_trace(self, finger: int, samples: Sequence[Any], **options: Any) -> dict[str, Any]:
        return await self.request("POST", "/v1/compute/trace",
                                  json=_body(finger=finger, samples=samples, **options))

    def stream(self, topics: str | Iterable[str] = ("estimate",), fingers: Sequence[int] | None = None,
               rate_hz: float | None = None, *, include_dropped: bool = False,
               open_timeout: float | None = 10) -> AsyncStream:
        """On the async client, the same as :meth:`astream`."""
        return self.astream(topics, fingers, rate_hz, include_dropped=include_dropped,
                            open_timeout=open_timeout)
