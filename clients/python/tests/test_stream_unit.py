"""Stream and AsyncStream against a tiny local WebSocket server that plays
the daemon's side of the protocol (hello, subscribed, batched frames,
dropped notices, errors, a refused upgrade)."""

from __future__ import annotations

import asyncio
import copy
import json
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from websockets.sync.server import serve

import handd_client as hc
from handd_client import Client

from test_schemas import ESTIMATE

HELLO = {"op": "hello", "version": "0.1.0", "topics": ["estimate", "joints", "raw", "status", "job"],
         "fingers": 4, "rate_hz": 1000.0}


def estimate(finger: int, seq: int) -> dict[str, Any]:
    data = copy.deepcopy(ESTIMATE)
    data.update(finger=finger, seq=seq * 10)
    return {"topic": "estimate", "finger": finger, "seq": seq, "t": 100.0 + seq, "data": data}


@contextmanager
def server(script: Callable[[Any, dict], None],
           process_request: Callable | None = None) -> Iterator[tuple[str, dict]]:
    """Runs ``script(ws, seen)`` for each connection; yields the base URL
    and ``seen`` (what the server received)."""
    seen: dict[str, Any] = {"subscribe": [], "headers": []}

    def handler(ws: Any) -> None:
        seen["headers"].append(ws.request.headers.get("Authorization"))
        script(ws, seen)

    with serve(handler, "127.0.0.1", 0, process_request=process_request) as srv:
        port = srv.socket.getsockname()[1]
        t = threading.Thread(target=srv.serve_forever, daemon=True)
        t.start()
        try:
            yield f"http://127.0.0.1:{port}", seen
        finally:
            srv.shutdown()
            t.join(5)


def daemon_script(ws: Any, seen: dict) -> None:
    ws.send(json.dumps(HELLO))
    sub = json.loads(ws.recv())
    seen["subscribe"].append(sub)
    ws.send(json.dumps({"op": "subscribed", "id": sub.get("id"), "topics": sub["topics"],
                        "fingers": sub.get("fingers", [0, 1, 2, 3]), "rate_hz": sub.get("rate_hz", 1000.0)}))
    newer = estimate(1, 2)
    newer["extra_key"] = 1
    ws.send(json.dumps([estimate(0, 1), {"op": "dropped", "topic": "estimate", "finger": 1, "count": 3}, newer]))
    ws.send(json.dumps({"topic": "tactile", "finger": 0, "seq": 1, "t": 1.0, "data": {}}))
    ws.send(json.dumps(estimate(0, 2)))
    ws.close()


def test_stream_reads_hello_subscribes_and_yields_data_messages():
    with server(daemon_script) as (url, seen):
        c = Client(url, token="tok-0123456789abcdef")
        with c.stream(["estimate"], fingers=[0, 1], rate_hz=100) as s:
            assert s.hello.fingers == 4 and s.subscribed.rate_hz == 100
            got = list(s)
    assert seen["subscribe"] == [{"op": "subscribe", "id": 1, "topics": ["estimate"],
                                  "fingers": [0, 1], "rate_hz": 100}]
    assert seen["headers"] == ["Bearer tok-0123456789abcdef"]
    assert [(type(m).__name__, m.finger, m.seq) for m in got] == [
        ("EstimateMessage", 0, 1), ("EstimateMessage", 1, 2), ("EstimateMessage", 0, 2)]
    assert got[1].extra == {"extra_key": 1} and got[1].data.seq == 20
    assert isinstance(got[0].data, hc.Estimate) and got[0].data.contact_point.link == "distal"


def test_stream_yields_dropped_notices_when_asked():
    with server(daemon_script) as (url, seen):
        with Client(url).stream("estimate", include_dropped=True) as s:
            got = list(s)
    assert seen["subscribe"] == [{"op": "subscribe", "id": 1, "topics": ["estimate"]}]
    assert seen["headers"] == [None]
    assert [type(m).__name__ for m in got] == ["EstimateMessage", "Dropped", "EstimateMessage", "EstimateMessage"]
    assert (got[1].finger, got[1].count) == (1, 3)


def refusing_script(ws: Any, seen: dict) -> None:
    ws.send(json.dumps(HELLO))
    sub = json.loads(ws.recv())
    ws.send(json.dumps({"op": "error", "id": sub.get("id"), "request": "subscribe",
                        "code": "invalid_request", "message": "fingers: 9 is not a finger (4 fingers)"}))
    ws.recv()  # until the client closes


def test_a_refused_subscription_raises_stream_error():
    with server(refusing_script) as (url, _):
        with pytest.raises(hc.StreamError) as e:
            Client(url).stream(["estimate"], fingers=[9])
    assert (e.value.code, e.value.request) == ("invalid_request", "subscribe")
    assert "9 is not a finger" in e.value.message


def unauthorized(connection: Any, request: Any) -> Any:
    r = connection.respond(401, json.dumps({"error": {"code": "unauthorized",
                                                      "message": "missing or wrong token"}}))
    return r


def test_a_refused_upgrade_raises_with_the_api_code():
    with server(daemon_script, process_request=unauthorized) as (url, _):
        with pytest.raises(hc.Unauthorized) as e:
            Client(url, token="wrong-token-0123456789").stream("estimate")
        assert (e.value.status, e.value.code) == (401, "unauthorized")

        async def main() -> None:
            async with Client(url).astream("estimate"):
                pass

        with pytest.raises(hc.Unauthorized):
            asyncio.run(main())


def closing_script(ws: Any, seen: dict) -> None:
    ws.send(json.dumps(HELLO))
    ws.recv()
    ws.send(json.dumps({"op": "subscribed", "topics": ["estimate"], "fingers": [0], "rate_hz": 1000.0}))
    ws.send(json.dumps(estimate(0, 1)))
    ws.close(1011, "internal error")


def test_a_stream_closed_with_an_error_raises():
    with server(closing_script) as (url, _):
        with Client(url).stream("estimate") as s:
            assert next(s).seq == 1
            with pytest.raises(hc.StreamClosed) as e:
                next(s)
    assert "1011" in e.value.message


def test_astream_is_an_async_iterator():
    async def main(url: str) -> list[Any]:
        out = []
        async for m in Client(url).astream(["estimate"], fingers=[0, 1], rate_hz=100):
            out.append(m)
        return out

    with server(daemon_script) as (url, seen):
        got = asyncio.run(main(url))
    assert seen["subscribe"][0]["rate_hz"] == 100
    assert [(m.finger, m.seq) for m in got] == [(0, 1), (1, 2), (0, 2)]
