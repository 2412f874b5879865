#!/usr/bin/env python3
"""Checks an MCAP recording of handd with the `mcap` package (an
implementation independent of the daemon's writer).

Opens the file as a seeking reader does (summary, chunk indexes), then
checks: the channels (/finger{i}/estimate, /finger{i}/joints, /job,
/session), their encodings (JSON messages with `jsonschema` schemas; the
session's events in CBOR, decoded here with cbor2), that sampled messages
validate against their channel's schema (jsonschema_rs, installed with
schemathesis), the message counts (the summary's statistics against a full
read, and about RATE per second per finger channel), consecutive `seq` per
finger, and log_time = the estimate's `t`. The session begins with its
start state and holds about RATE samples per second per finger, each with
its raw SENSORS frame.

Usage: mcap_check.py FILE [--fingers 4] [--seconds S] [--rate 1000]
       [--tolerance 0.05] [--min-job-messages N]
Exits 1 with the reasons on any failure; prints the counts.
"""

import argparse
import json
import sys
from collections import defaultdict

import cbor2
import jsonschema_rs
from mcap.reader import make_reader

SESSION = "/session"
SENSORS_BASE = 0x100


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--fingers", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=None,
                    help="the recording's length; counts must be about rate × seconds")
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--tolerance", type=float, default=0.05)
    ap.add_argument("--min-job-messages", type=int, default=0,
                    help="at least this many /job messages (job records)")
    a = ap.parse_args()
    problems = []

    with open(a.file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None or summary.statistics is None:
            print(f"{a.file}: no summary/statistics: a seeking reader cannot index it")
            return 1
        if not summary.chunk_indexes:
            problems.append("no chunk indexes in the summary")
        channels = summary.channels
        topics = {c.topic: c for c in channels.values()}
        want = {f"/finger{i}/{k}" for i in range(a.fingers) for k in ("estimate", "joints")}
        want.add("/job")
        want.add(SESSION)
        if set(topics) != want:
            problems.append(f"channels {sorted(topics)}, want {sorted(want)}")
        validators = {}
        for c in channels.values():
            if c.topic == SESSION:
                if c.message_encoding != "cbor" or c.schema_id != 0:
                    problems.append(f"{SESSION}: encoding {c.message_encoding!r}, "
                                    f"schema {c.schema_id}; want cbor without a schema")
                continue
            s = summary.schemas.get(c.schema_id)
            if c.message_encoding != "json":
                problems.append(f"{c.topic}: message encoding {c.message_encoding!r}")
            if s is None or s.encoding != "jsonschema":
                problems.append(f"{c.topic}: schema {s and s.encoding!r}, want jsonschema")
                continue
            validators[c.id] = jsonschema_rs.validator_for(json.loads(s.data))

        counted = defaultdict(int)
        last_seq = {}
        gaps = defaultdict(int)
        times = defaultdict(list)
        invalid = 0
        events = defaultdict(int)
        samples = defaultdict(int)
        sensor_frames = defaultdict(int)
        first_event = None
        for schema, channel, message in reader.iter_messages():
            counted[channel.id] += 1
            topic = channel.topic
            n = counted[channel.id]
            if topic == SESSION:
                # One entry: the event's kind, holding its fields.
                outer = cbor2.loads(message.data)
                if not isinstance(outer, dict) or len(outer) != 1:
                    problems.append(f"{SESSION}: an event that is not a one-entry map")
                    continue
                (kind, e), = outer.items()
                first_event = first_event or kind
                events[kind] += 1
                if kind == "sample":
                    samples[e["finger"]] += 1
                    if len(e["counts"]) != 4:
                        problems.append(f"{SESSION}: a sample with {len(e['counts'])} counts")
                elif kind == "frame" and not e["sent"]:
                    if SENSORS_BASE <= e["id"] < SENSORS_BASE + a.fingers:
                        sensor_frames[e["id"] - SENSORS_BASE] += 1
                elif kind == "start":
                    if "pipeline" not in e.get("core", {}):
                        problems.append(f"{SESSION}: a start event without the pipeline")
                continue
            body = json.loads(message.data)
            if n % 100 == 1 and channel.id in validators:
                errors = list(validators[channel.id].iter_errors(body))
                if errors:
                    invalid += 1
                    if invalid <= 3:
                        problems.append(f"{topic} message {n}: {errors[0]}")
            if message.log_time != message.publish_time:
                problems.append(f"{topic}: log_time != publish_time")
            if topic.endswith("/estimate"):
                finger = int(topic[len("/finger"):].split("/")[0])
                if body["finger"] != finger:
                    problems.append(f"{topic}: message for finger {body['finger']}")
                # log_time is t in whole microseconds (ties may round either way).
                if abs(message.log_time - body["t"] * 1e9) > 1000:
                    problems.append(f"{topic}: log_time {message.log_time} for t {body['t']}")
                seq = body["seq"]
                if message.sequence != seq % 2**32:
                    problems.append(f"{topic}: MCAP sequence {message.sequence}, seq {seq}")
                if topic in last_seq and seq != last_seq[topic] + 1:
                    gaps[topic] += 1
                last_seq[topic] = seq
                times[topic].append(message.log_time)
            elif topic == "/job":
                if body.get("status") not in ("queued", "running", "succeeded", "failed", "cancelled"):
                    problems.append(f"/job: status {body.get('status')!r}")
            elif topic.endswith("/joints"):
                if set(body) != {"finger", "sync", "joints"}:
                    problems.append(f"{topic}: keys {sorted(body)}")
                if not all(len(j) == 3 for j in body["joints"]):
                    problems.append(f"{topic}: joints are not rotation vectors")

    stats = summary.statistics
    for cid, n in counted.items():
        if stats.channel_message_counts.get(cid) != n:
            problems.append(f"{channels[cid].topic}: summary counts "
                            f"{stats.channel_message_counts.get(cid)}, read {n}")
    if sum(counted.values()) != stats.message_count:
        problems.append(f"summary message_count {stats.message_count}, read {sum(counted.values())}")
    jobs = counted.get(topics["/job"].id, 0) if "/job" in topics else 0
    if jobs < a.min_job_messages:
        problems.append(f"/job: {jobs} messages, want at least {a.min_job_messages}")
    for topic, gap in gaps.items():
        problems.append(f"{topic}: {gap} gaps in seq")
    if first_event != "start":
        problems.append(f"{SESSION}: the first event is {first_event!r}, want 'start'")
    for i in range(a.fingers):
        if samples[i] == 0 or samples[i] != sensor_frames[i]:
            problems.append(f"{SESSION}: finger {i}: {samples[i]} samples, "
                            f"{sensor_frames[i]} SENSORS frames")
        if a.seconds is not None:
            expected = a.rate * a.seconds
            if abs(samples[i] - expected) > expected * a.tolerance:
                problems.append(f"{SESSION}: finger {i}: {samples[i]} samples, want ≈ {expected:.0f}")

    print(f"{a.file}: {stats.message_count} messages, {len(channels)} channels, "
          f"{len(summary.chunk_indexes)} chunks")
    print(f"  {SESSION} events: {dict(sorted(events.items()))}")
    for topic in sorted(topics):
        cid = topics[topic].id
        n = counted.get(cid, 0)
        line = f"  {topic}: {n}"
        if topic in times and len(times[topic]) > 1:
            span = (times[topic][-1] - times[topic][0]) / 1e9
            rate = (n - 1) / span if span > 0 else 0.0
            line += f" in {span:.3f} s = {rate:.1f}/s"
            if abs(rate - a.rate) > a.rate * a.tolerance:
                problems.append(f"{topic}: {rate:.1f} messages/s, want ≈ {a.rate}")
        if a.seconds is not None and topic not in ("/job", SESSION):
            expected = a.rate * a.seconds
            if abs(n - expected) > expected * a.tolerance:
                problems.append(f"{topic}: {n} messages, want ≈ {expected:.0f}")
        print(line)
    for p in problems[:20]:
        print("FAIL:", p)
    if len(problems) > 20:
        print(f"FAIL: ... and {len(problems) - 20} more")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
