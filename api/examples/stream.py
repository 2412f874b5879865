#!/usr/bin/env python3
"""Prints the contact force magnitude of every finger at 10 Hz, from
handd's WebSocket stream (/v1/stream), reconnecting when the connection
drops.

    pip install websockets
    python api/examples/stream.py                       # http://127.0.0.1:7400
    python api/examples/stream.py --url http://127.0.0.1:7400 --token SECRET
    python api/examples/stream.py --count 20            # 20 lines, then exit 0
    python api/examples/stream.py --seconds 5           # 5 s, then exit 0

One line per tick: the sample time and, per finger, |F| in newtons, or
"-" while the finger is not in contact. The subscription asks for
rate_hz 10, so the daemon decimates (1 estimate in 100); each message's
seq is consecutive, and a gap means the connection lost messages.
Exits 1 when --count/--seconds ran out without data.
"""

import argparse
import asyncio
import json
import sys
import time
import urllib.parse

import websockets


def stream_url(base):
    u = urllib.parse.urlsplit(base if "://" in base else f"http://{base}")
    scheme = {"https": "wss", "wss": "wss"}.get(u.scheme, "ws")
    return f"{scheme}://{u.netloc}/v1/stream"


def force(data):
    f = data.get("force_magnitude")
    return "-" if f is None else f"{f:.3f} N"


async def session(url, state, args):
    """One connection: hello, subscribe, print until it closes or the
    limits are reached. Returns True when done."""
    auth = {"Authorization": f"Bearer {args.token}"} if args.token else {}
    async with websockets.connect(url, additional_headers=auth, open_timeout=10) as ws:
        hello = json.loads(await ws.recv())
        fingers = hello.get("fingers", 0)
        print(f"# connected to handd {hello.get('version')}: {fingers} fingers at "
              f"{hello.get('rate_hz')} Hz", flush=True)
        await ws.send(json.dumps({"op": "subscribe", "id": 1, "topics": ["estimate"], "rate_hz": 10}))
        latest = {}
        async for frame in ws:
            value = json.loads(frame)
            for m in value if isinstance(value, list) else [value]:
                if m.get("op") == "error":
                    print(f"# error: {m.get('code')}: {m.get('message')}", file=sys.stderr)
                    state["failed"] = True
                    return True
                if m.get("op") == "dropped":
                    print(f"# dropped {m['count']} messages of finger {m.get('finger')}", flush=True)
                if m.get("topic") != "estimate":
                    continue
                latest[m["finger"]] = m
                # A line once every finger has this tick's estimate.
                if len(latest) == fingers:
                    t = max(e["t"] for e in latest.values())
                    cols = "  ".join(f"f{f} {force(latest[f]['data']):>9}" for f in sorted(latest))
                    print(f"t={t:.2f}  {cols}", flush=True)
                    latest.clear()
                    state["lines"] += 1
                    if args.count and state["lines"] >= args.count:
                        return True
    return False


async def main():
    p = argparse.ArgumentParser(description="Force magnitude per finger at 10 Hz from handd.")
    p.add_argument("--url", default="http://127.0.0.1:7400", help="the daemon (http://host:port)")
    p.add_argument("--token", help="the daemon's token, if it has one")
    p.add_argument("--count", type=int, help="exit 0 after this many lines")
    p.add_argument("--seconds", type=float, help="exit 0 after this many seconds (with data)")
    args = p.parse_args()
    url = stream_url(args.url)
    state = {"lines": 0, "failed": False}
    deadline = time.monotonic() + args.seconds if args.seconds else None
    delay = 0.5
    while True:
        left = deadline - time.monotonic() if deadline else None
        if left is not None and left <= 0:
            break
        lines = state["lines"]
        try:
            if await asyncio.wait_for(session(url, state, args), left):
                break
            print("# the daemon closed the stream; reconnecting", file=sys.stderr)
        except asyncio.TimeoutError:
            break
        except websockets.exceptions.InvalidStatus as e:
            if e.response.status_code in (401, 403):
                print("# the daemon refused the token (--token)", file=sys.stderr)
                return 1
            print(f"# {e}; reconnecting in {delay:.1f} s", file=sys.stderr)
        except (OSError, websockets.exceptions.WebSocketException) as e:
            print(f"# {type(e).__name__}: {e}; reconnecting in {delay:.1f} s", file=sys.stderr)
        if state["lines"] > lines:
            delay = 0.5
        await asyncio.sleep(delay)
        delay = min(delay * 2, 10.0)
    return 0 if state["lines"] > 0 and not state["failed"] else 1


if __name__ == "__main__":
    try:
        sys.exit(asyncio.run(main()))
    except KeyboardInterrupt:
        sys.exit(130)
