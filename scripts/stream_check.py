"""Every message a live handd sends on its streams, against api/schemas/.

A third-party client (the `websockets` library, a plain HTTP client for
SSE) talks to a running daemon and validates every message it receives
with `jsonschema` (draft 2020-12):

1. /v1/stream: `hello`; a subscription to every topic, all fingers, full
   rate, held for --seconds (a tare job runs meanwhile, so `job` messages
   come); every estimate, joints and raw message is validated, seq must be
   consecutive per topic and finger with no `dropped`, the joints of each
   joints message equal those of the same sample's estimate, and each
   finger must get at least --min-rate estimates per second (reported);
2. `unsubscribed`, and `error` for a frame that is not JSON, an unknown
   op, an unknown topic and a pose published while the simulated arm sets
   it; `ok` with the hand's state for a `disable` command;
3. a decimated subscription (`rate_hz` 100, one finger): about 100
   messages per second, consecutive seq, each the sample whose seq is 10x
   the message's;
4. GET /v1/estimates/stream?fingers=0&rate_hz=50 read for 2 s: every
   `data:` validated, event = topic, id = seq; a bad query answered 400;
5. a client that stops reading for 4 s gets `dropped` notices whose count
   is the seq gap that follows;
6. with a token: a WebSocket without it is refused (401), `?token=` works.

Exits non-zero with the reasons on any failure.
Usage: python scripts/stream_check.py --url http://127.0.0.1:PORT [--token T]
       [--seconds 10] [--min-rate 990]
"""

import argparse
import asyncio
import collections
import http.client
import json
import sys
import time
import urllib.parse
import urllib.request

import websockets

import stream_schemas as ss

failures = []
counts = collections.Counter()


def fail(msg):
    failures.append(msg)
    print(f"FAIL {msg}", flush=True)


def validate(msg, where):
    """Validates one server message; counts it by kind."""
    kind = ss.schema_for(msg) or "unknown"
    counts[kind] += 1
    for e in ss.check_message(msg):
        if sum(1 for f in failures if f.startswith(where)) < 20:
            fail(f"{where}: {e}")
        else:
            counts["violations not shown"] += 1


def messages(frame):
    """The messages of one text frame (one object or a batch array)."""
    try:
        value = json.loads(frame)
    except ValueError:
        fail(f"a frame that is not JSON: {frame[:120]!r}")
        return []
    # The first frames are also validated whole (one message or a batch);
    # every message is validated on its own by validate().
    counts["frames"] += 1
    if counts["frames"] <= 200:
        for e in ss.errors("stream-frame.json", value):
            fail(f"frame: {e}")
    elif isinstance(value, list) and not value:
        fail("an empty batch")
    return value if isinstance(value, list) else [value]


class Conn:
    """A WebSocket with a queue of received messages (batches split)."""

    def __init__(self, ws):
        self.ws = ws
        self.pending = collections.deque()

    async def send(self, obj):
        await self.ws.send(obj if isinstance(obj, str) else json.dumps(obj))

    async def next(self, timeout=5.0):
        while not self.pending:
            frame = await asyncio.wait_for(self.ws.recv(), timeout)
            self.pending.extend(messages(frame))
        return self.pending.popleft()

    async def answer(self, ops, timeout=5.0, where="answer"):
        """The next control message whose op is in `ops`; data messages on
        the way are validated and skipped."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {ops} within {timeout} s")
            m = await self.next(left)
            validate(m, where)
            if isinstance(m, dict) and m.get("op") in ops:
                return m


def ws_url(base, token=None):
    u = urllib.parse.urlsplit(base)
    scheme = "wss" if u.scheme == "https" else "ws"
    q = f"?token={urllib.parse.quote(token)}" if token else ""
    return f"{scheme}://{u.netloc}/v1/stream{q}"


def headers(token):
    return {"Authorization": f"Bearer {token}"} if token else {}


def http_json(method, url, token, body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method, headers=headers(token))
    if data is not None:
        req.add_header("Content-Type", "application/json")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


def connect(url, token=None):
    return websockets.connect(url, additional_headers=headers(token), max_size=2**24,
                              open_timeout=10, ping_interval=None)


async def full_rate(args):
    """Parts 1 and 2 on one connection."""
    async with connect(ws_url(args.url), args.token) as ws:
        c = Conn(ws)
        hello = await c.next()
        validate(hello, "hello")
        if hello.get("op") != "hello":
            fail(f"the first message is not hello: {hello}")
            return
        n = hello.get("fingers", 0)
        if sorted(hello.get("topics", [])) != sorted(ss.TOPICS):
            fail(f"hello offers {hello.get('topics')}, not the six topics of the simulated hand")
        await c.send({"op": "subscribe", "id": 1, "topics": list(ss.TOPICS)})
        sub = await c.answer({"subscribed", "error"}, where="subscribe")
        if sub.get("op") != "subscribed" or sub.get("id") != 1:
            fail(f"subscribe answered {sub}")
        elif sub.get("fingers") != list(range(n)) or sub.get("rate_hz") != 1000:
            fail(f"subscribed to {sub}, not all {n} fingers at 1000 Hz")
        frames = await record(c, args)
        await unsubscribe_all(c)
        await check_full_rate(frames, n, args)
        await provoke(c, n)


async def record(c, args):
    """Receives for --seconds (after 0.5 s of settling) while a tare job
    runs; returns [(receive time, message)]."""
    loop = asyncio.get_running_loop()
    t_end = time.monotonic() + 0.5 + args.seconds
    job = loop.run_in_executor(None, http_json, "POST", f"{args.url}/v1/jobs", args.token,
                               {"kind": "tare", "duration_s": 0.5})
    out = []
    for m in c.pending:
        out.append((time.monotonic(), m))
    c.pending.clear()
    while (now := time.monotonic()) < t_end:
        try:
            frame = await asyncio.wait_for(c.ws.recv(), t_end - now)
        except asyncio.TimeoutError:
            break
        t = time.monotonic()
        out.append((t, frame))
    status, body = await job
    if status != 202:
        fail(f"POST /v1/jobs tare answered {status} {body}")
    return out, t_end - args.seconds


async def check_full_rate(recorded, n, args):
    frames, t_start = recorded
    t0 = time.perf_counter()
    msgs = []
    for t, f in frames:
        for m in ([f] if isinstance(f, dict) else messages(f)):
            msgs.append((t, m))
    seqs = collections.defaultdict(list)
    per_finger = collections.Counter()
    seconds = collections.defaultdict(collections.Counter)
    sample_times = collections.defaultdict(list)
    est_joints = {}
    joints_msgs = []
    est_t = {}
    truth_msgs = []
    for t, m in msgs:
        validate(m, "full rate")
        if not isinstance(m, dict):
            continue
        if m.get("op") == "dropped":
            fail(f"dropped at full rate: {m}")
            continue
        topic = m.get("topic")
        if topic is None:
            continue
        finger = m.get("finger")
        seqs[(topic, finger)].append(m.get("seq"))
        data = m.get("data") or {}
        if topic in ss.PER_FINGER and data.get("finger") != finger:
            fail(f"{topic}: envelope finger {finger} but data finger {data.get('finger')}")
        if topic == "estimate":
            if data.get("seq") != m.get("seq"):
                fail(f"estimate at full rate: envelope seq {m.get('seq')} != data seq {data.get('seq')}")
            est_joints[(finger, data.get("sync"), m.get("seq"))] = data.get("joints")
            est_t[(finger, m.get("seq"))] = m.get("t")
            if t >= t_start:
                per_finger[finger] += 1
                seconds[finger][int(t - t_start)] += 1
                sample_times[finger].append(m.get("t"))
        elif topic == "joints":
            joints_msgs.append((finger, data.get("sync"), m.get("seq"), data.get("joints")))
        elif topic == "sim_truth":
            truth_msgs.append((finger, m.get("seq"), m.get("t"), data.get("t")))
    mismatched = sum(1 for f, s, q, j in joints_msgs if (f, s, q) in est_joints and est_joints[(f, s, q)] != j)
    matched = sum(1 for f, s, q, _ in joints_msgs if (f, s, q) in est_joints)
    if mismatched or matched < len(joints_msgs) * 0.9:
        fail(f"joints messages: {matched} of {len(joints_msgs)} found as estimates, {mismatched} differ")
    # The simulator's truth comes with the same t (and seq) as its sample's
    # estimate.
    unlike = [x for x in truth_msgs if (x[0], x[1]) in est_t and not (est_t[(x[0], x[1])] == x[2] == x[3])]
    paired = sum(1 for x in truth_msgs if (x[0], x[1]) in est_t)
    if unlike or paired < len(truth_msgs) * 0.9:
        fail(f"sim_truth messages: {paired} of {len(truth_msgs)} paired with estimates, "
             f"{len(unlike)} with another t, first {unlike[:2]}")
    for (topic, finger), s in sorted(seqs.items(), key=lambda kv: (kv[0][0], kv[0][1] or 0)):
        gaps = [(a, b) for a, b in zip(s, s[1:]) if b != a + 1]
        if gaps:
            fail(f"{topic} finger {finger}: {len(gaps)} seq gaps, first {gaps[:3]}")
    for topic in ss.PER_FINGER:
        for f in range(n):
            if not seqs.get((topic, f)):
                fail(f"no {topic} messages for finger {f}")
    status = len(seqs.get(("status", None), []))
    if not 8 * args.seconds <= status <= 12 * args.seconds + 5:
        fail(f"{status} status messages in {args.seconds + 0.5} s, not about 10 Hz")
    if not seqs.get(("job", None)):
        fail("no job message while a tare job ran")
    last_status = next((m["data"] for _, m in reversed(msgs)
                        if isinstance(m, dict) and m.get("topic") == "status"), {})
    spans = {f: (min(ts), max(ts)) for f, ts in sample_times.items() if ts}
    print("per second: " + "; ".join(
        f"finger {f} {[seconds[f][k] for k in range(int(args.seconds))]}" for f in range(n)))
    print("sample clock span in the window: " + ", ".join(
        f"finger {f} {spans[f][1] - spans[f][0]:.2f} s" for f in sorted(spans)) +
        f"; hand: sample_rate_hz {last_status.get('sample_rate_hz')}, "
        f"sync_gaps {last_status.get('bus', {}).get('sync_gaps')}, "
        f"gaps {[x.get('gaps') for x in last_status.get('fingers', [])]}; "
        f"load average {open('/proc/loadavg').read().split()[:3]}")
    rates = {f: per_finger[f] / args.seconds for f in range(n)}
    full = [min(seconds[f][k] for k in range(int(args.seconds))) for f in range(n)] if n else []
    line = ", ".join(f"finger {f} {rates[f]:.1f}/s (slowest second {full[f]})" for f in range(n))
    print(f"estimate rate over {args.seconds:g} s: {line}")
    for f in range(n):
        if rates[f] < args.min_rate:
            fail(f"finger {f}: {rates[f]:.1f} estimates/s, below {args.min_rate}/s")
    print(f"full rate: {len(frames)} frames, {len(msgs)} messages validated in "
          f"{time.perf_counter() - t0:.1f} s; {status} status, "
          f"{len(seqs.get(('job', None), []))} job messages")


async def unsubscribe_all(c):
    """Ends the full-rate subscription and reads what was still on the way."""
    await c.send({"op": "unsubscribe", "id": "u1"})
    m = await c.answer({"unsubscribed", "error"}, where="unsubscribe")
    if m.get("op") != "unsubscribed" or m.get("id") != "u1" or sorted(m.get("topics", [])) != sorted(ss.TOPICS):
        fail(f"unsubscribe (all) answered {m}")
    # Anything still queued from before the unsubscribe.
    await asyncio.sleep(0.3)
    c.pending.clear()
    while True:
        try:
            c.pending.extend(messages(await asyncio.wait_for(c.ws.recv(), 0.2)))
        except asyncio.TimeoutError:
            break
    for m in c.pending:
        validate(m, "after unsubscribe")
    c.pending.clear()


async def provoke(c, n):
    """Part 2: error, ok."""
    async def expect_error(frame, request, rid, what):
        await c.send(frame)
        m = await c.answer({"error", "ok", "subscribed", "unsubscribed"}, where=what)
        if m.get("op") != "error":
            fail(f"{what}: answered {m}, not an error")
        elif request is not ... and m.get("request") != request:
            fail(f"{what}: error names request {m.get('request')!r}, not {request!r}")
        elif rid is not None and m.get("id") != rid:
            fail(f"{what}: error has id {m.get('id')!r}, not {rid!r}")
        else:
            print(f"{what}: {m.get('code')}: {m.get('message')}")
        return m

    e = await expect_error("{not json", None, None, "bad JSON")
    if e.get("code") != "invalid_request":
        fail(f"bad JSON: code {e.get('code')}, not invalid_request")
    await expect_error({"op": "frobnicate", "id": 11}, ..., 11, "unknown op")
    e = await expect_error({"op": "subscribe", "id": 12, "topics": ["pressure"]}, "subscribe", 12, "bad topic")
    if e.get("code") != "invalid_request":
        fail(f"bad topic: code {e.get('code')}, not invalid_request")
    await expect_error({"op": "subscribe", "id": 13, "topics": ["estimate"], "fingers": [n]},
                       "subscribe", 13, "finger out of range")
    pose = {"position": [0.0, 0.0, 0.1], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    await expect_error({"op": "publish", "id": 14, "topic": "pose", "data": pose},
                       "publish", 14, "pose with the simulated arm")
    await c.send({"op": "command", "id": 15, "command": "disable"})
    m = await c.answer({"ok", "error"}, where="command disable")
    if m.get("op") != "ok" or m.get("id") != 15 or m.get("request") != "command":
        fail(f"command disable answered {m}")
    elif m.get("data", {}).get("enabled") is not False:
        fail(f"after disable the hand says enabled = {m['data'].get('enabled')}")
    else:
        print(f"command disable: ok, hand state {m['data'].get('state')}")


async def decimated(args):
    """Part 3 (with ?token= when there is a token)."""
    async with connect(ws_url(args.url, args.token)) as ws:
        c = Conn(ws)
        validate(await c.next(), "hello (token in query)")
        await c.send({"op": "subscribe", "id": "d", "topics": ["estimate"], "fingers": [0], "rate_hz": 100})
        sub = await c.answer({"subscribed", "error"}, where="decimated")
        if sub.get("op") != "subscribed" or sub.get("rate_hz") != 100 or sub.get("fingers") != [0]:
            fail(f"subscribe at 100 Hz answered {sub}")
        got = []
        t_end = time.monotonic() + 3.0
        while time.monotonic() < t_end:
            try:
                m = await c.next(max(0.01, t_end - time.monotonic()))
            except asyncio.TimeoutError:
                break
            validate(m, "decimated")
            got.append((time.monotonic(), m))
        data = [m for _, m in got if m.get("topic") == "estimate"]
        others = [m for _, m in got if m.get("topic") != "estimate"]
        if others:
            fail(f"decimated: {len(others)} other messages, e.g. {others[0]}")
        if any(m.get("finger") != 0 for m in data):
            fail("decimated: a message for another finger than 0")
        seq = [m.get("seq") for m in data]
        if any(b != a + 1 for a, b in zip(seq, seq[1:])):
            fail(f"decimated: seq not consecutive: {seq[:20]} …")
        wrong = [m for m in data if m.get("data", {}).get("seq") != 10 * m.get("seq", -1)]
        if wrong:
            fail(f"decimated: {len(wrong)} messages whose sample seq is not 10 x seq, e.g. "
                 f"seq {wrong[0].get('seq')} sample {wrong[0].get('data', {}).get('seq')}")
        if len(got) > 1:
            span = got[-1][0] - got[0][0]
            rate = (len(data) - 1) / span if span > 0 else 0
        else:
            rate = 0
        print(f"decimated: {len(data)} estimates in 3 s, {rate:.1f}/s at rate_hz 100")
        if not 95 <= rate <= 105:
            fail(f"decimated: {rate:.1f} messages/s at rate_hz 100")


async def slow_client(args):
    """A client that stops reading for 4 s at the full rate falls behind the
    hub's ring: it must get `dropped` notices (validated) whose count is
    the gap in seq that follows."""
    async with connect(ws_url(args.url), args.token) as ws:
        c = Conn(ws)
        await c.next()
        await c.send({"op": "subscribe", "id": "s", "topics": ["estimate", "joints", "raw"]})
        await c.answer({"subscribed", "error"}, where="slow client")
        await asyncio.sleep(4.0)
        last, drops, explained = {}, 0, 0
        t_end = time.monotonic() + 3.0
        pending_drop = {}
        while time.monotonic() < t_end:
            try:
                m = await c.next(max(0.01, t_end - time.monotonic()))
            except asyncio.TimeoutError:
                break
            validate(m, "slow client")
            if m.get("op") == "dropped":
                drops += 1
                pending_drop[(m.get("topic"), m.get("finger"))] = m.get("count")
            elif "topic" in m:
                key = (m["topic"], m.get("finger"))
                if key in pending_drop and key in last:
                    if m["seq"] - last[key] - 1 == pending_drop[key]:
                        explained += 1
                    else:
                        fail(f"slow client: dropped {pending_drop[key]} but seq went {last[key]} -> {m['seq']}")
                pending_drop.pop(key, None)
                last[key] = m["seq"]
        print(f"slow client: {drops} dropped notices, {explained} checked against the seq gap")
        if drops == 0:
            fail("slow client: no dropped notice after 4 s without reading at the full rate")


async def refused_without_token(args):
    if not args.token:
        return
    try:
        async with connect(ws_url(args.url)):
            fail("a WebSocket without the token was accepted")
    except websockets.exceptions.InvalidStatus as e:
        code = e.response.status_code
        if code != 401:
            fail(f"a WebSocket without the token: {code}, not 401")
        else:
            print("no token: 401")


def sse(args):
    """Part 4: the SSE endpoint with a plain HTTP client."""
    u = urllib.parse.urlsplit(args.url)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=5)
    h = headers(args.token) | {"Accept": "text/event-stream"}
    conn.request("GET", "/v1/estimates/stream?fingers=0&rate_hz=50", headers=h)
    r = conn.getresponse()
    ctype = r.getheader("Content-Type", "")
    if r.status != 200 or not ctype.startswith("text/event-stream"):
        fail(f"SSE: {r.status} {ctype}")
        return
    t_end = time.monotonic() + 2.0
    events, event = [], {}
    while time.monotonic() < t_end:
        line = r.fp.readline()
        if not line:
            break
        line = line.decode().rstrip("\r\n")
        if not line:
            if event:
                events.append(event)
            event = {}
        elif line.startswith(":"):
            continue
        else:
            k, _, v = line.partition(":")
            event[k] = event.get(k, "") + v.removeprefix(" ")
    conn.close()
    seqs = []
    for ev in events:
        try:
            m = json.loads(ev.get("data", ""))
        except ValueError:
            fail(f"SSE: data is not JSON: {ev}")
            continue
        validate(m, "SSE")
        if m.get("op") == "dropped":
            fail(f"SSE: dropped at 50 Hz: {m}")
            continue
        if ev.get("event") != m.get("topic") or ev.get("id") != str(m.get("seq")):
            fail(f"SSE: event {ev.get('event')!r} id {ev.get('id')!r} for {m.get('topic')} seq {m.get('seq')}")
        if m.get("finger") != 0:
            fail(f"SSE: finger {m.get('finger')} in a stream of finger 0")
        seqs.append(m.get("seq"))
    if any(b != a + 1 for a, b in zip(seqs, seqs[1:])):
        fail(f"SSE: seq not consecutive: {seqs[:20]}")
    print(f"SSE: {len(events)} events in 2 s at rate_hz 50")
    if not 80 <= len(events) <= 110:
        fail(f"SSE: {len(events)} events in 2 s at rate_hz 50, not about 100")
    for query in ("rate_hz=0", "fingers=99", "topics=pressure"):
        status, body = http_json("GET", f"{args.url}/v1/estimates/stream?{query}", args.token)
        if status != 400 or not isinstance(body, dict) or set(body.get("error", {})) != {"code", "message"}:
            fail(f"SSE ?{query}: {status} {body}, not 400 with an error body")


async def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--url", required=True, help="the daemon, e.g. http://127.0.0.1:7400")
    p.add_argument("--token")
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--min-rate", type=float, default=990.0)
    args = p.parse_args()
    steps = [("full rate", full_rate(args)), ("decimated", decimated(args)),
             ("slow client", slow_client(args)), ("token", refused_without_token(args))]
    for name, step in steps:
        try:
            await asyncio.wait_for(step, args.seconds + 60)
        except Exception as e:  # any failure of a step is reported, the rest still run
            fail(f"{name}: {type(e).__name__}: {e}")
    try:
        await asyncio.wait_for(asyncio.to_thread(sse, args), 30)
    except Exception as e:
        fail(f"SSE: {type(e).__name__}: {e}")
    shown = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    print(f"stream_check: validated {shown}")
    print(f"stream_check: {'ok' if not failures else f'{len(failures)} failures'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(asyncio.run(main()))
