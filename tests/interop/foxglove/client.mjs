// handd's /foxglove against the Foxglove WebSocket protocol's reference
// client (@foxglove/ws-protocol). Connects, checks serverInfo and the
// advertised channels (every schema must parse as JSON), subscribes to
// /finger0/estimate and /tf, decodes messages until it has MIN_MESSAGES
// estimates and MIN_MESSAGES transforms, checks their JSON; receives the
// hand's URDF as Foxglove's 3D panel looks for it (the /robot_description
// topic and parameter, the same text) and checks that every link of the
// URDF is a frame on /tf; then exits 0.
// Any failure exits 1 with a message; the whole run is bounded in time.
//
//   node client.mjs ws://127.0.0.1:7400/foxglove [min_messages] [timeout_s]
//
// FOXGLOVE_ALL=1 also subscribes to every other channel (a load
// measurement: their messages are parsed and counted, not checked).

import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const url = process.argv[2] ?? "ws://127.0.0.1:7400/foxglove";
const MIN_MESSAGES = Number(process.argv[3] ?? 500);
const TIMEOUT_S = Number(process.argv[4] ?? 30);
const ALL = process.env.FOXGLOVE_ALL === "1";

const ESTIMATE_KEYS = ["t", "seq", "finger", "joints", "contact", "force", "force_magnitude", "quality"];
const TRANSFORM_KEYS = ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"];

function fail(message) {
  console.error(`foxglove interop: FAIL: ${message}`);
  process.exit(1);
}

const timer = setTimeout(
  () => fail(`timed out after ${TIMEOUT_S} s (${JSON.stringify(progress())})`),
  TIMEOUT_S * 1000,
);

const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const decoder = new TextDecoder();

let serverInfo = null;
let channels = new Map(); // topic -> channel
const subs = new Map(); // subscription id -> topic
const counts = { "/finger0/estimate": 0, "/tf": 0 };
let lastSeq = null;
let seqGaps = 0;
let lastTimestamp = 0n;
let firstAt = null;
let bytes = 0;
let others = 0;
const statuses = [];
let urdf = null; // from the /robot_description topic
let urdfParam = null; // from the /robot_description parameter
let urdfLinks = [];
const tfFrames = new Set();

function progress() {
  return {
    serverInfo: serverInfo !== null,
    channels: channels.size,
    counts,
    statuses,
    urdf: urdf !== null,
    urdfParam: urdfParam !== null,
    missingFrames: urdfLinks.filter((l) => !tfFrames.has(l)),
  };
}

client.on("error", (e) => fail(`client error: ${e?.message ?? e}`));
client.on("close", (ev) => {
  if (!done) fail(`connection closed early (code ${ev?.code}) ${JSON.stringify(progress())}`);
});
client.on("status", (s) => {
  statuses.push(s);
  if (s.level === 2) fail(`server error status: ${s.message}`);
});

client.on("open", () => {
  if (ws.protocol !== FoxgloveClient.SUPPORTED_SUBPROTOCOL) {
    fail(`server selected subprotocol ${JSON.stringify(ws.protocol)}`);
  }
});

client.on("serverInfo", (info) => {
  if (serverInfo !== null) fail("serverInfo sent twice");
  if (typeof info.name !== "string" || !Array.isArray(info.capabilities)) {
    fail(`serverInfo lacks name/capabilities: ${JSON.stringify(info)}`);
  }
  serverInfo = info;
});

client.on("advertise", (list) => {
  if (serverInfo === null) fail("advertise before serverInfo");
  for (const ch of list) {
    if (ch.encoding !== "json") fail(`${ch.topic}: encoding ${ch.encoding}, expected json`);
    if (ch.schemaEncoding !== "jsonschema") fail(`${ch.topic}: schemaEncoding ${ch.schemaEncoding}`);
    let schema;
    try {
      schema = JSON.parse(ch.schema);
    } catch (e) {
      fail(`${ch.topic}: schema is not JSON: ${e.message}`);
    }
    if (schema.type !== "object") fail(`${ch.topic}: schema type ${schema.type}`);
    channels.set(ch.topic, ch);
  }
  const fingers = Number(serverInfo.metadata?.fingers ?? 0);
  const expected = ["/tf", "/status", "/job"];
  for (let i = 0; i < fingers; i++) {
    expected.push(`/finger${i}/estimate`, `/finger${i}/joints`, `/finger${i}/contact`);
  }
  for (const t of expected) if (!channels.has(t)) fail(`channel ${t} not advertised`);
  if (channels.get("/tf").schemaName !== "foxglove.FrameTransforms") {
    fail(`/tf schemaName ${channels.get("/tf").schemaName}`);
  }
  if (!channels.has("/robot_description")) fail("channel /robot_description not advertised");
  if (channels.get("/robot_description").schemaName !== "std_msgs/msg/String") {
    fail(`/robot_description schemaName ${channels.get("/robot_description").schemaName}`);
  }
  if (!serverInfo.capabilities.includes("parameters")) {
    fail(`serverInfo capabilities ${JSON.stringify(serverInfo.capabilities)} lack parameters`);
  }
  const topics = ALL ? [...channels.keys()] : [...Object.keys(counts), "/robot_description"];
  for (const topic of new Set(topics)) {
    subs.set(client.subscribe(channels.get(topic).id), topic);
  }
  client.getParameters(["/robot_description"], "urdf");
});

client.on("parameterValues", ({ parameters, id }) => {
  if (id !== "urdf") fail(`parameterValues for id ${id}`);
  const p = parameters.find((x) => x.name === "/robot_description");
  if (p === undefined || typeof p.value !== "string") {
    fail(`no /robot_description parameter: ${JSON.stringify(parameters).slice(0, 200)}`);
  }
  urdfParam = p.value;
  if (urdf !== null && urdf !== urdfParam) fail("the URDF topic and parameter differ");
  maybeDone();
});

let done = false;

client.on("message", ({ subscriptionId, timestamp, data }) => {
  const topic = subs.get(subscriptionId);
  if (topic === undefined) fail(`message for unknown subscription ${subscriptionId}`);
  bytes += data.byteLength;
  let msg;
  try {
    msg = JSON.parse(decoder.decode(data));
  } catch (e) {
    fail(`${topic}: payload is not JSON: ${e.message}`);
  }
  if (timestamp < lastTimestamp - 1_000_000_000n) fail(`${topic}: timestamp went back by > 1 s`);
  lastTimestamp = timestamp > lastTimestamp ? timestamp : lastTimestamp;
  const now = Number(process.hrtime.bigint()) / 1e9;
  if (firstAt === null) firstAt = now;
  if (topic === "/robot_description") {
    if (urdf !== null) fail("/robot_description sent twice");
    if (typeof msg.data !== "string" || !msg.data.includes("<robot")) {
      fail(`/robot_description is not a URDF: ${JSON.stringify(msg).slice(0, 200)}`);
    }
    urdf = msg.data;
    if (urdfParam !== null && urdf !== urdfParam) fail("the URDF topic and parameter differ");
    // Every link but the root (hand, a child of world) is a joint's child.
    urdfLinks = [...urdf.matchAll(/<link name="([^"]+)"/g)].map((m) => m[1]);
    if (urdfLinks.length < 2) fail(`URDF with links ${urdfLinks}`);
    maybeDone();
    return;
  }
  if (!(topic in counts)) {
    others += 1;
    return;
  }
  if (topic === "/finger0/estimate") {
    for (const k of ESTIMATE_KEYS) if (!(k in msg)) fail(`estimate lacks ${k}: ${JSON.stringify(msg)}`);
    if (msg.finger !== 0) fail(`estimate of finger ${msg.finger} on /finger0/estimate`);
    if (lastSeq !== null) {
      if (msg.seq <= lastSeq) fail(`seq not increasing: ${lastSeq} then ${msg.seq}`);
      seqGaps += msg.seq - lastSeq - 1;
    }
    lastSeq = msg.seq;
  } else {
    if (!Array.isArray(msg.transforms) || msg.transforms.length === 0) {
      fail(`/tf without transforms: ${JSON.stringify(msg)}`);
    }
    for (const tf of msg.transforms) {
      for (const k of TRANSFORM_KEYS) if (!(k in tf)) fail(`transform lacks ${k}: ${JSON.stringify(tf)}`);
      tfFrames.add(tf.child_frame_id);
      const q = tf.rotation;
      const norm = Math.hypot(q.x, q.y, q.z, q.w);
      if (Math.abs(norm - 1) > 1e-6) fail(`transform rotation not unit: ${JSON.stringify(q)}`);
    }
  }
  counts[topic] += 1;
  maybeDone();
});

function maybeDone() {
  const framesOk = urdf !== null && urdfLinks.every((l) => tfFrames.has(l));
  if (!done && framesOk && urdfParam !== null && Object.values(counts).every((c) => c >= MIN_MESSAGES)) {
    done = true;
    const total = counts["/finger0/estimate"] + counts["/tf"] + others;
    const secs = Number(process.hrtime.bigint()) / 1e9 - firstAt;
    console.log(
      `foxglove interop: ok: ${channels.size} channels, ${total} messages ` +
        `(${counts["/finger0/estimate"]} estimates, ${counts["/tf"]} transforms, ${others} others) in ${secs.toFixed(2)} s ` +
        `= ${(total / secs).toFixed(0)} msg/s, ${(bytes / secs / 1024).toFixed(0)} KiB/s; ` +
        `estimate seq gaps ${seqGaps}; status messages ${statuses.length}; ` +
        `URDF of ${urdf.length} bytes (topic = parameter), its ${urdfLinks.length} links all frames on /tf`,
    );
    clearTimeout(timer);
    client.close();
    setTimeout(() => process.exit(0), 50);
  }
}
