"""The client against a live daemon (the simulated hand, with a token); see
conftest.py. The tests run in this order and share the daemon: enable,
calibrate finger 0's base joint, read estimates and streams, fail a job,
e-stop last."""

from __future__ import annotations

import asyncio
import re
import time

import pytest

import handd_client as hc
from handd_client import AsyncClient, Client

pytestmark = pytest.mark.integration

# The default hand model (docs/src/streams.md): 4 fingers of 2 joints.
FINGERS = 4
JOINTS = 2


@pytest.fixture(scope="module")
def client(daemon):
    with Client(daemon.url, token=daemon.token, timeout=30) as c:
        yield c


def test_health_needs_no_token(daemon):
    with Client(daemon.url) as c:
        h = c.health()
    assert h.status == "ok" and h.source == "sim"
    assert re.fullmatch(r"\d+\.\d+\.\d+\S*", h.version)
    assert h.uptime_s >= 0


@pytest.mark.parametrize("token", [None, "wrong-token-0123456789"])
def test_without_the_token_the_hand_is_refused(daemon, token):
    with Client(daemon.url, token=token) as c:
        with pytest.raises(hc.Unauthorized) as e:
            c.hand()
    assert (e.value.status, e.value.code) == (401, "unauthorized")


def test_hand(client):
    h = client.hand()
    assert isinstance(h, hc.Hand)
    assert h.source == "sim" and h.enabled is False and h.state in ("disabled", "unknown")
    assert [f.index for f in h.fingers] == list(range(FINGERS))
    assert all(f.calibrations == [None] * JOINTS for f in h.fingers)  # a fresh data directory
    assert all(f.frames > 0 for f in h.fingers)
    assert isinstance(h.bus, hc.BusHealth) and h.bus.frames > 0
    assert len(h.hand_pose.position) == 3


def test_enable(client):
    assert client.enable().enabled is True
    deadline = time.monotonic() + 5
    while client.hand().state != "enabled":
        assert time.monotonic() < deadline, "the hand did not report enabled within 5 s"
        time.sleep(0.05)


def test_an_unknown_job_is_not_found(client):
    with pytest.raises(hc.NotFound) as e:
        client.job(999_999)
    assert (e.value.status, e.value.code) == (404, "not_found")


def test_a_job_for_a_finger_that_does_not_exist_is_refused(client):
    with pytest.raises(hc.BadRequest) as e:
        client.calibrate(FINGERS + 5, 0, duration_s=3)
    assert (e.value.status, e.value.code) == (400, "invalid_request")
    assert "finger" in e.value.message


def test_calibrate_one_joint(client):
    started = time.monotonic()
    r = client.calibrate(0, 0, duration_s=3, timeout=120)
    took = time.monotonic() - started
    assert took >= 3, f"a 3 s calibration ended after {took:.1f} s"
    assert isinstance(r, hc.CalibrationResult)
    assert r.calibration_id >= 1 and r.activated is True
    per_axis = r.report["per_axis"]
    assert len(per_axis) == 3
    # 10 s runs give 0.1° mean error (docs/src/tour.md); 3 s must stay well under 2°.
    assert all(0 < a["mean_abs_error_deg"] < 2 for a in per_axis), per_axis
    assert client.hand().fingers[0].calibrations == [r.calibration_id, None]
    job = client.jobs(kind="calibration", limit=1)[0]
    assert (job.kind, job.status, job.error) == ("calibration", "succeeded", None)
    assert job.result["calibration_id"] == r.calibration_id
    assert client.job(job.id).params["duration_s"] == 3


def test_estimates(client):
    es = client.estimates()
    assert len(es) == FINGERS and all(isinstance(e, hc.Estimate) for e in es)
    now = time.time()
    for i, e in enumerate(es):
        assert e.finger == i and len(e.joints) == JOINTS and len(e.quality.out_of_range) == JOINTS
        assert abs(e.t - now) < 5 and 0 <= e.age_s < 1
        assert e.contact == "none" and e.contact_point is None and e.force is None
        assert e.quality.calibration_missing is True  # every finger lacks a joint
    # Finger 0's base joint reads its calibration (sensor noise, not exactly
    # zero); its distal joint and every other finger read zero.
    assert any(x != 0 for x in es[0].joints[0])
    assert es[0].joints[1] == [0.0, 0.0, 0.0]
    assert all(j == [0.0, 0.0, 0.0] for e in es[1:] for j in e.joints)


def test_stream_gets_estimates_of_the_requested_fingers(client):
    version = client.health().version
    per: dict[int, list[hc.EstimateMessage]] = {1: [], 2: []}
    with client.stream(["estimate"], fingers=[1, 2], rate_hz=50, recv_timeout=5) as s:
        assert (s.hello.version, s.hello.fingers) == (version, FINGERS)
        assert (s.subscribed.fingers, s.subscribed.rate_hz, s.subscribed.topics) == ([1, 2], 50, ["estimate"])
        for m in s:
            assert isinstance(m, hc.EstimateMessage) and m.finger in per
            assert m.data.finger == m.finger and isinstance(m.data, hc.Estimate)
            per[m.finger].append(m)
            if min(len(v) for v in per.values()) >= 10:
                break
    for msgs in per.values():
        seqs = [m.seq for m in msgs]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), seqs  # consecutive
        dt = (msgs[-1].t - msgs[0].t) / (len(msgs) - 1)
        assert 0.015 < dt < 0.025, f"{dt} s between messages at 50 Hz"


def test_stream_status(client):
    with client.stream("status", recv_timeout=5) as s:
        m = next(iter(s))
    assert isinstance(m, hc.StatusMessage) and isinstance(m.data, hc.Hand)
    assert m.data.enabled is True and len(m.data.fingers) == FINGERS


def test_astream_estimates_and_joints(client):
    async def main() -> tuple[dict, dict]:
        est: dict[int, hc.EstimateMessage] = {}
        jts: dict[int, hc.JointsMessage] = {}
        async with client.astream(["estimate", "joints"], fingers=[0], rate_hz=100) as s:
            assert s.subscribed.fingers == [0]
            async for m in s:
                assert m.finger == 0
                (est if isinstance(m, hc.EstimateMessage) else jts)[m.seq] = m
                if len(est) >= 10 and len(jts) >= 10:
                    break
        return est, jts

    est, jts = asyncio.run(asyncio.wait_for(main(), 20))
    assert all(isinstance(m, hc.JointsMessage) for m in jts.values())
    common = sorted(set(est) & set(jts))
    assert common, (sorted(est), sorted(jts))
    # The joints topic carries the joints of the same sample's estimate.
    for seq in common:
        assert jts[seq].data.joints == est[seq].data.joints
        assert jts[seq].data.sync == est[seq].data.sync


def test_stream_refuses_a_finger_that_does_not_exist(client):
    with pytest.raises(hc.StreamError) as e:
        client.stream(["estimate"], fingers=[FINGERS + 5])
    assert (e.value.code, e.value.request) == ("invalid_request", "subscribe")


def test_stream_without_the_token_is_refused(daemon):
    with pytest.raises(hc.Unauthorized) as e:
        Client(daemon.url, token="wrong-token-0123456789").stream("estimate")
    assert (e.value.status, e.value.code) == (401, "unauthorized")


def test_a_failed_job_raises_job_failed(client):
    # Finger 1 has no calibration: a trace job fails with not_calibrated.
    with pytest.raises(hc.JobFailed) as e:
        client.trace(1, hc.cylinder([0.30, 0.0, 0.10], [0, 0, 1], 0.07), timeout=60)
    assert e.value.code == "not_calibrated"
    assert e.value.job.status == "failed" and e.value.job.kind == "trace"
    assert client.job(e.value.job.id).error.code == "not_calibrated"


def test_compute_force_and_a_refused_compute(client):
    ans = client.compute_force(0, [[0.0, 0.05, 0.0], [0.0, 0.05, 0.0]],
                               {"link": JOINTS - 1, "point": [0.02, 0.0, 0.0]})
    assert ans["force_magnitude"] > 0 and len(ans["force"]) == 3
    with pytest.raises(hc.BadRequest) as e:
        client.compute_force(0, [[0.0, 0.05, 0.0]], {"link": 0, "point": [0.02, 0.0, 0.0]})
    assert e.value.code == "invalid_request" and "joints" in e.value.message


def test_async_client(daemon):
    async def main() -> hc.Hand:
        async with AsyncClient(daemon.url, token=daemon.token) as c:
            with pytest.raises(hc.NotFound) as e:
                await c.job(999_999)
            assert e.value.code == "not_found"
            return await c.hand()

    h = asyncio.run(main())
    assert h.enabled is True and h.fingers[0].calibrations[0] is not None


def test_estop_last(client):
    assert client.estop().state == "estopped"
    with pytest.raises(hc.Conflict) as e:
        client.enable()
    assert (e.value.status, e.value.code) == (409, "estopped")
    h = client.recover()
    assert h.state == "disabled" and h.enabled is False
