asyncapi: 3.0.0
info:
  title: handd streams
  version: 0.1.0
  license:
    name: MIT OR Apache-2.0
  description: |
    The live streams of handd: the estimates of every finger
    at the sensor rate (1 kHz), joint deflections, raw sensor readings, the
    hand's state and job changes, over a WebSocket (`/v1/stream`) and, for
    curl and any HTTP client, as Server-Sent Events
    (`/v1/estimates/stream`). The HTTP API is described in `openapi.yaml`;
    the payloads here are the same JSON (`status` is the body of
    `GET /v1/hand`, `job` a record of `GET /v1/jobs/{id}`, `estimate` an
    entry of `GET /v1/estimates/latest`).

    Every message is a JSON object; its JSON Schema (draft 2020-12) is in
    `api/schemas/`. Units are SI (m, rad, N, s, V).

    **WebSocket `/v1/stream`** (text frames). On connect the server sends
    `hello`. The client sends one request per frame: `subscribe`,
    `unsubscribe`, `publish` (the hand pose) or `command`
    (`estop`/`enable`/`disable`/`recover`); each may carry an `id`, echoed
    in its answer (`subscribed`, `unsubscribed`, `ok` or `error`). Data
    messages are `{"topic", "finger" (per-finger topics), "seq", "t",
    "data"}`. A frame may carry several messages as a JSON array, in order
    (`api/schemas/stream-frame.json`).

    - `seq` counts per topic and finger and is consecutive unless messages
      were lost: a sample missed on the bus shows as a gap; messages the
      client fell behind on are skipped and announced by a `dropped`
      notice (with their count) before the next message of that topic and
      finger.
    - While a finger's sensor node is silent its estimates go on at the
      sensor rate (decimated like the others), each with the last sample's
      values and `t`, `quality.stale: true`, the age of those values in
      `age_s`, and the next `seq`.
    - `rate_hz` decimates sample topics by k = round(1000 / rate_hz): a
      message is sent when the sample's seq is a multiple of k and carries
      seq / k, so it stays consecutive at any rate. `status` comes at
      10 Hz and `job` on change whatever the rate.
    - Limits: a client frame over 64 KiB closes the connection with 1009;
      the server pings every 15 s; a client silent for 45 s, or one whose
      socket does not take a frame for 30 s, is closed; so is (with 1008)
      a session without a subscription for the subscribe timeout (30 s by
      default; a successful `publish` or `command` counts as use). The
      server never waits for a slow client: its queue is bounded, it gets
      the newest data and `dropped` notices. Beyond the daemon's caps on
      stream sessions (WebSocket and SSE together, in all and per client
      address) the upgrade is answered 503 `too_many_sessions` with
      `Retry-After`.

    **SSE `/v1/estimates/stream`** — query `fingers=0,1`, `rate_hz=100`,
    `topics=estimate,joints` (defaults: all fingers, full rate,
    `estimate`). Each event is `event: <topic>`, `id: <seq>`,
    `data: <the same data message as on the WebSocket>`; skipped messages
    come as `event: dropped` with a `dropped` message; a `: keepalive`
    comment every 15 s. A bad query is answered 400 with the HTTP API's
    error body.

    **Auth** as for the HTTP API: when the daemon has a token, a
    `Authorization: Bearer <token>` header, or (for browsers, which cannot
    set headers on a WebSocket or an EventSource) a `token` query
    parameter; the HTTP API's other routes refuse a query token.
defaultContentType: application/json
servers:
  ws:
    host: 127.0.0.1:7400
    protocol: ws
    description: A local daemon (loopback), WebSocket.
    security:
      - $ref: '#/components/securitySchemes/bearer'
      - $ref: '#/components/securitySchemes/tokenQuery'
  http:
    host: 127.0.0.1:7400
    protocol: http
    description: A local daemon (loopback), Server-Sent Events.
    security:
      - $ref: '#/components/securitySchemes/bearer'
      - $ref: '#/components/securitySchemes/tokenQuery'

channels:
  stream:
    address: /v1/stream
    title: WebSocket stream
    description: |
      Both directions on one WebSocket. Every server frame is a
      `stream-frame` (one message or an array of them).
    servers:
      - $ref: '#/servers/ws'
    messages:
      hello: {$ref: '#/components/messages/hello'}
      subscribed: {$ref: '#/components/messages/subscribed'}
      unsubscribed: {$ref: '#/components/messages/unsubscribed'}
      ok: {$ref: '#/components/messages/ok'}
      error: {$ref: '#/components/messages/error'}
      dropped: {$ref: '#/components/messages/dropped'}
      estimate: {$ref: '#/components/messages/estimate'}
      joints: {$ref: '#/components/messages/joints'}
      raw: {$ref: '#/components/messages/raw'}
      status: {$ref: '#/components/messages/status'}
      job: {$ref: '#/components/messages/job'}
      sim_truth: {$ref: '#/components/messages/sim_truth'}
      subscribe: {$ref: '#/components/messages/subscribe'}
      unsubscribe: {$ref: '#/components/messages/unsubscribe'}
      publish: {$ref: '#/components/messages/publish'}
      command: {$ref: '#/components/messages/command'}
    bindings:
      ws:
        method: GET
        query:
          type: object
          properties:
            token:
              type: string
              description: The daemon's token, for clients that cannot set a header.
        bindingVersion: 0.1.0
  estimatesStream:
    address: /v1/estimates/stream
    title: Server-Sent Events
    description: |
      `GET` with `Accept: text/event-stream` (any `Accept` works). Each
      event's `data:` line is one data message or a `dropped` notice, as on
      the WebSocket.
    servers:
      - $ref: '#/servers/http'
    messages:
      estimate: {$ref: '#/components/messages/estimate'}
      joints: {$ref: '#/components/messages/joints'}
      raw: {$ref: '#/components/messages/raw'}
      status: {$ref: '#/components/messages/status'}
      job: {$ref: '#/components/messages/job'}
      sim_truth: {$ref: '#/components/messages/sim_truth'}
      dropped: {$ref: '#/components/messages/dropped'}

operations:
  receiveHello:
    action: receive
    channel: {$ref: '#/channels/stream'}
    summary: The server's first message on a new connection.
    messages:
      - $ref: '#/channels/stream/messages/hello'
  subscribe:
    action: send
    channel: {$ref: '#/channels/stream'}
    summary: Subscribe to topics (fingers, rate).
    messages:
      - $ref: '#/channels/stream/messages/subscribe'
    reply:
      channel: {$ref: '#/channels/stream'}
      messages:
        - $ref: '#/channels/stream/messages/subscribed'
        - $ref: '#/channels/stream/messages/error'
  unsubscribe:
    action: send
    channel: {$ref: '#/channels/stream'}
    summary: End subscriptions.
    messages:
      - $ref: '#/channels/stream/messages/unsubscribe'
    reply:
      channel: {$ref: '#/channels/stream'}
      messages:
        - $ref: '#/channels/stream/messages/unsubscribed'
        - $ref: '#/channels/stream/messages/error'
  publishPose:
    action: send
    channel: {$ref: '#/channels/stream'}
    summary: Publish the hand's pose (as PUT /v1/hand/pose).
    messages:
      - $ref: '#/channels/stream/messages/publish'
    reply:
      channel: {$ref: '#/channels/stream'}
      messages:
        - $ref: '#/channels/stream/messages/ok'
        - $ref: '#/channels/stream/messages/error'
  sendCommand:
    action: send
    channel: {$ref: '#/channels/stream'}
    summary: A hand command (as POST /v1/hand/<command>).
    messages:
      - $ref: '#/channels/stream/messages/command'
    reply:
      channel: {$ref: '#/channels/stream'}
      messages:
        - $ref: '#/channels/stream/messages/ok'
        - $ref: '#/channels/stream/messages/error'
  receiveData:
    action: receive
    channel: {$ref: '#/channels/stream'}
    summary: The data messages of the subscribed topics, and drop notices.
    messages:
      - $ref: '#/channels/stream/messages/estimate'
      - $ref: '#/channels/stream/messages/joints'
      - $ref: '#/channels/stream/messages/raw'
      - $ref: '#/channels/stream/messages/status'
      - $ref: '#/channels/stream/messages/job'
      - $ref: '#/channels/stream/messages/sim_truth'
      - $ref: '#/channels/stream/messages/dropped'
  receiveEvents:
    action: receive
    channel: {$ref: '#/channels/estimatesStream'}
    summary: Server-Sent Events of the data messages.
    messages:
      - $ref: '#/channels/estimatesStream/messages/estimate'
      - $ref: '#/channels/estimatesStream/messages/joints'
      - $ref: '#/channels/estimatesStream/messages/raw'
      - $ref: '#/channels/estimatesStream/messages/status'
      - $ref: '#/channels/estimatesStream/messages/job'
      - $ref: '#/channels/estimatesStream/messages/sim_truth'
      - $ref: '#/channels/estimatesStream/messages/dropped'
    bindings:
      http:
        method: GET
        query:
          type: object
          additionalProperties: false
          properties:
            fingers:
              type: string
              pattern: '^[0-9]+(,[0-9]+)*$'
              description: Comma-separated finger indices (default all).
            rate_hz:
              type: number
              exclusiveMinimum: 0
              maximum: 1000
              description: Messages per second per finger (default the full 1000 Hz).
            topics:
              type: string
              pattern: '^(estimate|joints|raw|status|job|sim_truth)(,(estimate|joints|raw|status|job|sim_truth))*$'
              description: Comma-separated topics (default estimate).
            token:
              type: string
              description: The daemon's token, when it has one and no header is sent.
        bindingVersion: 0.3.0

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: '`Authorization: Bearer <token>` when the daemon has a token.'
    tokenQuery:
      type: httpApiKey
      name: token
      in: query
      description: The token as a query parameter (browsers' WebSockets cannot set headers).
  messages:
    hello:
      name: hello
      title: hello
      summary: What the server offers (version, topics, fingers, rate).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/hello.json'}
      examples:
        - payload: {op: hello, version: 0.1.0, topics: [estimate, joints, raw, status, job], fingers: 4, rate_hz: 1000}
    subscribed:
      name: subscribed
      title: subscribed
      summary: The subscription as it now stands.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/subscribed.json'}
      examples:
        - payload: {op: subscribed, id: 1, topics: [estimate], fingers: [0, 1], rate_hz: 100}
    unsubscribed:
      name: unsubscribed
      title: unsubscribed
      summary: The topics no longer sent.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/unsubscribed.json'}
    ok:
      name: ok
      title: ok
      summary: A publish or command succeeded.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/ok.json'}
    error:
      name: error
      title: error
      summary: A refused request (the connection stays open).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/error.json'}
      examples:
        - payload: {op: error, id: 7, request: subscribe, code: invalid_request, message: 'unknown topic "pressure"'}
    dropped:
      name: dropped
      title: dropped
      summary: Messages skipped because the client fell behind.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/dropped.json'}
      examples:
        - payload: {op: dropped, topic: estimate, finger: 2, count: 120}
    estimate:
      name: estimate
      title: estimate
      summary: One finger's estimate at one sample (joint deflections, contact, force).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/estimate.json'}
    sim_truth:
      name: sim_truth
      title: sim_truth
      summary: The simulator's truth of one finger's sample, with the same t as its estimate (the simulated hand only).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/sim_truth.json'}
    joints:
      name: joints
      title: joints
      summary: One finger's joint deflections at one sample.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/joints.json'}
    raw:
      name: raw
      title: raw
      summary: One finger's ADC counts and voltages at one sample.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/raw.json'}
    status:
      name: status
      title: status
      summary: The hand's state (the body of GET /v1/hand), 10 Hz.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/status.json'}
    job:
      name: job
      title: job
      summary: A job record (as GET /v1/jobs/{id}), on every change.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/server/job.json'}
    subscribe:
      name: subscribe
      title: subscribe
      summary: Subscribe to topics, for some fingers, at a rate.
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/client/subscribe.json'}
      examples:
        - payload: {op: subscribe, id: 1, topics: [estimate], fingers: [0, 1], rate_hz: 100}
    unsubscribe:
      name: unsubscribe
      title: unsubscribe
      summary: End subscriptions (all when topics is omitted).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/client/unsubscribe.json'}
    publish:
      name: publish
      title: publish
      summary: The hand's pose from a real arm (as PUT /v1/hand/pose).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/client/publish.json'}
    command:
      name: command
      title: command
      summary: estop, enable, disable or recover (as POST /v1/hand/<command>).
      payload:
        schemaFormat: application/schema+json;version=2020-12
        schema: {$ref: './schemas/client/command.json'}
      examples:
        - payload: {op: command, id: 4, command: estop}
