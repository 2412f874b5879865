"""The HTTP clients against httpx.MockTransport: error answers become the
exceptions with the API's code, the token goes in the Authorization header,
job methods send the documented bodies, poll and raise on failure."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import httpx
import pytest

import handd_client as hc
from handd_client import AsyncClient, Client


def error(status: int, code: str, message: str, headers: dict | None = None) -> httpx.Response:
    return httpx.Response(status, json={"error": {"code": code, "message": message}},
                          headers=headers)


CASES = [
    (400, "invalid_request", hc.BadRequest),
    (401, "unauthorized", hc.Unauthorized),
    (404, "not_found", hc.NotFound),
    (404, "unknown_route", hc.NotFound),
    (405, "method_not_allowed", hc.MethodNotAllowed),
    (408, "body_timeout", hc.RequestTimeout),
    (409, "estopped", hc.Conflict),
    (409, "not_enabled", hc.Conflict),
    (413, "payload_too_large", hc.PayloadTooLarge),
    (415, "unsupported_media_type", hc.UnsupportedMediaType),
    (422, "unsolvable", hc.Unsolvable),
    (503, "too_many_sessions", hc.ServiceUnavailable),
]


@pytest.mark.parametrize("status,code,cls", CASES, ids=[f"{s}-{c}" for s, c, _ in CASES])
def test_error_answers_raise_with_the_code(status, code, cls):
    msg = f"the daemon says {code}"
    c = Client("http://handd.test", transport=httpx.MockTransport(lambda r: error(status, code, msg)))
    with pytest.raises(cls) as e:
        c.hand()
    assert isinstance(e.value, hc.HanddError)
    assert (e.value.status, e.value.code, e.value.message) == (status, code, msg)
    assert str(e.value) == f"{status} {code}: {msg}"


def test_an_error_body_that_is_not_the_api_s():
    c = Client("http://handd.test", transport=httpx.MockTransport(
        lambda r: httpx.Response(502, text="Bad Gateway")))
    with pytest.raises(hc.ServerError) as e:
        c.health()
    assert (e.value.status, e.value.code, e.value.message) == (502, None, "Bad Gateway")


def test_retry_after_is_kept():
    c = Client("http://handd.test", transport=httpx.MockTransport(
        lambda r: error(503, "too_many_connections", "full", {"Retry-After": "5"})))
    with pytest.raises(hc.ServiceUnavailable) as e:
        c.estimates()
    assert e.value.retry_after == 5.0


def test_a_2xx_answer_that_is_not_json():
    c = Client("http://handd.test", transport=httpx.MockTransport(
        lambda r: httpx.Response(200, content=b"{not json", headers={"content-type": "application/json"})))
    with pytest.raises(hc.ProtocolError):
        c.health()


@pytest.mark.parametrize("token", [None, "s3cret-token-0123456789"])
def test_the_token_goes_in_the_authorization_header(token):
    seen: list[httpx.Request] = []

    def handler(r: httpx.Request) -> httpx.Response:
        seen.append(r)
        return httpx.Response(200, json={"status": "ok", "version": "0.1.0", "uptime_s": 1, "source": "sim"})

    h = Client("handd.test:7400", token=token, transport=httpx.MockTransport(handler)).health()
    assert (h.status, h.version, h.uptime_s, h.source) == ("ok", "0.1.0", 1.0, "sim")
    assert str(seen[0].url) == "http://handd.test:7400/v1/health"
    if token is None:
        assert "authorization" not in seen[0].headers
    else:
        assert seen[0].headers["authorization"] == f"Bearer {token}"


def test_stream_url():
    assert hc.stream_url("http://127.0.0.1:7400") == "ws://127.0.0.1:7400/v1/stream"
    assert hc.stream_url("https://hand.example/handd/") == "wss://hand.example/handd/v1/stream"
    assert hc.stream_url("127.0.0.1:9") == "ws://127.0.0.1:9/v1/stream"


# ---- jobs ----

def job_record(job_id: int, kind: str, status: str, result: Any = None, err: Any = None,
               message: str | None = None) -> dict[str, Any]:
    return {"id": job_id, "kind": kind, "status": status, "params": {"kind": kind},
            "progress": 1.0 if status != "running" else 0.5, "message": message,
            "result": result, "error": err, "created_at": 1797000000.0,
            "started_at": 1797000000.1, "finished_at": None if status == "running" else 1797000003.0}


class FakeJobs:
    """A daemon that accepts one job as id 7 and answers its polls with the
    given records in turn (the last one repeats)."""

    def __init__(self, records: list[dict[str, Any]]):
        self.records = records
        self.bodies: list[Any] = []
        self.polls = 0
        self.cancelled = False

    def __call__(self, r: httpx.Request) -> httpx.Response:
        if r.method == "POST" and r.url.path == "/v1/jobs":
            self.bodies.append(json.loads(r.content))
            return httpx.Response(202, json={"id": 7, "status": "queued"})
        if r.method == "GET" and r.url.path == "/v1/jobs/7":
            rec = self.records[min(self.polls, len(self.records) - 1)]
            self.polls += 1
            return httpx.Response(200, json=rec)
        if r.method == "POST" and r.url.path == "/v1/jobs/7/cancel":
            self.cancelled = True
            return httpx.Response(200, json=job_record(7, "calibration", "cancelled"))
        return error(404, "unknown_route", f"no route {r.method} {r.url.path}")


CAL_RESULT = {"calibration_id": 3, "activated": True, "report": {"per_axis": [{}, {}, {}]}}


def test_calibrate_sends_the_job_waits_and_returns_the_result():
    fake = FakeJobs([job_record(7, "calibration", "running"),
                     job_record(7, "calibration", "succeeded", CAL_RESULT)])
    c = Client("http://handd.test", transport=httpx.MockTransport(fake))
    r = c.calibrate(0, 1, duration_s=3)
    assert fake.bodies == [{"kind": "calibration", "finger": 0, "joint": 1, "duration_s": 3,
                            "activate": True}]
    assert fake.polls == 2
    assert isinstance(r, hc.CalibrationResult)
    assert (r.calibration_id, r.activated, len(r.report["per_axis"])) == (3, True, 3)


def test_trace_and_localize_bodies_leave_out_what_is_not_given():
    trace_result = {"points": [[0.3, -0.06, 0.1]], "diameter": 0.127, "diameter_mm": 127.0,
                    "n_samples": 10, "n_contacts": 1, "probed_radius": 0.064, "cylinder_fit": None,
                    "fit": {"center": [0.3, 0, 0.1], "axis": [0, 0, 1], "radius": 0.0635,
                            "rms_residual": 0.0003, "diameter": 0.127, "max_abs_residual": 0.001,
                            "radius_mm": 63.5, "diameter_mm": 127.0, "rms_residual_mm": 0.3,
                            "n_points": 1}}
    fake = FakeJobs([job_record(7, "trace", "succeeded", trace_result)])
    c = Client("http://handd.test", transport=httpx.MockTransport(fake))
    t = c.trace(0, hc.cylinder([0.3, 0, 0.1], [0, 0, 1], 0.07), passes=1)
    assert fake.bodies[0] == {"kind": "trace", "finger": 0, "passes": 1, "target": {
        "kind": "cylinder", "center": [0.3, 0, 0.1], "axis": [0, 0, 1], "radius": 0.07}}
    assert isinstance(t.fit, hc.ShapeFit) and t.fit.radius == 0.0635 and t.cylinder_fit is None
    fake.records = [job_record(7, "localize", "succeeded", {"best": 0, "candidates": []})]
    res = c.localize(0, (0.3, -0.0635, 0.1), (0, 1, 0), perturbations=3)
    assert fake.bodies[1] == {"kind": "localize", "finger": 0, "perturbations": 3,
                              "approach": {"point": [0.3, -0.0635, 0.1], "direction": [0, 1, 0]}}
    assert res == {"best": 0, "candidates": []}


def test_a_failed_job_raises_job_failed_with_its_code():
    err = {"code": "not_calibrated", "message": "finger 1 joint 0 has no active calibration"}
    fake = FakeJobs([job_record(7, "trace", "running"), job_record(7, "trace", "failed", None, err)])
    c = Client("http://handd.test", transport=httpx.MockTransport(fake))
    with pytest.raises(hc.JobFailed) as e:
        c.trace(1, hc.cylinder([0.3, 0, 0.1], [0, 0, 1], 0.07))
    assert (e.value.code, e.value.message, e.value.status) == ("not_calibrated", err["message"], None)
    assert e.value.job.id == 7 and e.value.job.error.code == "not_calibrated"
    assert isinstance(e.value, hc.HanddError)


def test_a_cancelled_job_raises_job_cancelled():
    fake = FakeJobs([job_record(7, "calibration", "cancelled", message="lease expired")])
    c = Client("http://handd.test", transport=httpx.MockTransport(fake))
    with pytest.raises(hc.JobCancelled) as e:
        c.calibrate(0, 0)
    assert e.value.message == "lease expired"


def test_waiting_past_the_timeout_cancels_the_job():
    fake = FakeJobs([job_record(7, "calibration", "running")])
    c = Client("http://handd.test", transport=httpx.MockTransport(fake))
    with pytest.raises(hc.JobTimeout):
        c.wait_job(c.submit_job({"kind": "calibration", "finger": 0, "joint": 0}), timeout=0.3, poll_s=0.05)
    assert fake.cancelled and fake.polls >= 2


def test_a_refused_job_raises_before_waiting():
    c = Client("http://handd.test", transport=httpx.MockTransport(
        lambda r: error(409, "not_enabled", "enable it first")))
    with pytest.raises(hc.Conflict) as e:
        c.calibrate(0, 0)
    assert e.value.code == "not_enabled"


def test_compute_bodies():
    seen: list[tuple[str, Any]] = []

    def handler(r: httpx.Request) -> httpx.Response:
        seen.append((r.url.path, json.loads(r.content)))
        return httpx.Response(200, json={"ok": True})

    c = Client("http://handd.test", transport=httpx.MockTransport(handler))
    c.compute_force(0, [[0, 0.1, 0], [0, 0, 0]], {"link": "distal", "point": [0.02, 0, -0.007]})
    c.compute_trace(0, [{"t": 0, "joints": [[0, 0, 0], [0, 0, 0]]}], fit="circle", axis=[0, 0, 1], window=None)
    c.compute_localize(0, [{"joints": []}, {"joints": []}], faces=["distal:-z"])
    c.compute_calibration([{"t": 0, "v": [2.5, 2.5]}], [{"t": 0, "angles": [0, 0, 0]}], sync="auto")
    assert seen == [
        ("/v1/compute/force", {"finger": 0, "joints": [[0, 0.1, 0], [0, 0, 0]],
                               "contact": {"link": "distal", "point": [0.02, 0, -0.007]}}),
        ("/v1/compute/trace", {"finger": 0, "samples": [{"t": 0, "joints": [[0, 0, 0], [0, 0, 0]]}],
                               "fit": "circle", "axis": [0, 0, 1]}),
        ("/v1/compute/localize", {"finger": 0, "readings": [{"joints": []}, {"joints": []}],
                                  "faces": ["distal:-z"]}),
        ("/v1/compute/calibration", {"samples": [{"t": 0, "v": [2.5, 2.5]}],
                                     "truth": [{"t": 0, "angles": [0, 0, 0]}], "sync": "auto"}),
    ]


# ---- the async twin ----

def test_async_client_errors_and_jobs():
    err = {"code": "not_calibrated", "message": "no calibration"}
    fake = FakeJobs([job_record(7, "trace", "running"), job_record(7, "trace", "failed", None, err)])

    async def main() -> None:
        async with AsyncClient("http://handd.test", token="tok-0123456789abcdef",
                               transport=httpx.MockTransport(fake)) as c:
            with pytest.raises(hc.JobFailed) as e:
                await c.trace(1, hc.cylinder([0.3, 0, 0.1], [0, 0, 1], 0.07))
            assert e.value.code == "not_calibrated"
            with pytest.raises(hc.NotFound) as e2:
                await c.job(12)
            assert e2.value.code == "unknown_route"

    asyncio.run(main())
    assert fake.bodies[0]["kind"] == "trace" and fake.polls == 2


def test_async_client_sends_the_token():
    seen: list[httpx.Request] = []

    def handler(r: httpx.Request) -> httpx.Response:
        seen.append(r)
        return httpx.Response(200, json={"estimates": [None, None]})

    async def main() -> Any:
        async with AsyncClient("http://handd.test", token="tok-0123456789abcdef",
                               transport=httpx.MockTransport(handler)) as c:
            return await c.estimates()

    assert asyncio.run(main()) == [None, None]
    assert seen[0].headers["authorization"] == "Bearer tok-0123456789abcdef"
    assert seen[0].url.path == "/v1/estimates/latest"
