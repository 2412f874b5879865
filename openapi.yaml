openapi: 3.1.0
info:
  title: handd API
  version: 0.1.0
  license:
    name: MIT OR Apache-2.0
    identifier: MIT OR Apache-2.0
  description: |
    handd owns the CAN bus of a compliant robot hand (the SDM hand: flexure
    joints read by hall-effect angle sensors, one tendon actuator) and turns
    the sensor stream into joint deflections, contacts and contact forces.
    This document describes every HTTP endpoint of the
    daemon: health and metrics, the hand's state and commands, the hand
    model, stored calibrations, jobs (calibration, tare, trace, localize,
    grasp), the newest estimates and the four stateless computations on
    recorded data. The WebSocket and Server-Sent-Event streams are
    described in `api/asyncapi.yaml`, not here.

    The stateless compute bodies are also answered on the command line by
    `handd compute <kind> [FILE]` (`kind` one of `calibration`, `force`,
    `localize`, `trace`; the body is read from FILE or standard input, the
    answer printed on standard output; `--model FILE` or `HANDD_MODEL` sets
    the default hand model), with the same bodies as
    `POST /v1/compute/<kind>`.

    **Conventions** (`docs/src/conventions.md`): JSON in and out. SI units everywhere —
    metres (m), radians (rad), newtons (N), newton-metres (N·m), seconds
    (s), volts (V). Some answers add `*_deg` / `*_mm` copies beside the SI
    values, never instead of them. Vectors are `[x, y, z]`; rotations are
    unit quaternions `{"x","y","z","w"}`; a pose is
    `{"position", "orientation"}`; matrices are arrays of rows. A joint
    deflection is a rotation vector θ in the joint's rest frame (x along the
    link toward the tip = twist, y = flexion, z = pad normal = abduction),
    rotation `exp([θ]×)`. Ids are positive integers; timestamps `*_at` are
    Unix time, s. Non-finite numbers are refused (JSON cannot carry them).
    In requests, `finger` is the finger's index in the model's `fingers`.

    Every compute request may carry a `model` (a full hand model); without
    it the daemon's current model is used (on the command line the
    `--model` file or the built-in SDM-like hand). The calibration request
    accepts a `model` and ignores it.

    **Authentication.** Without a token the daemon listens on loopback only
    and every endpoint is open to local clients. When a token is configured,
    every request except `GET /v1/health` needs
    `Authorization: Bearer <token>` (scheme `bearerAuth`); a missing or wrong
    token is answered 401. Only where a browser cannot send that header —
    the WebSocket upgrades `/v1/stream` and `/foxglove` and the event
    stream `/v1/estimates/stream` — may the token come as a `token` query
    parameter instead; on any other route a `token` query parameter is
    answered 401 (send the header). Binding to a non-loopback address
    without a token is refused at start-up.

    **Limits.** A connection must send each request's head within the
    header timeout (10 s by default, from the connection or the request's
    first byte) and may stay idle between requests for the idle timeout
    (60 s); a request body that pauses for the body timeout (10 s) is
    answered 408. Beyond the open-connection caps (512 in all, 256 per
    client address by default) a connection is answered 503
    `too_many_connections` with `Retry-After` and closed; beyond the
    stream-session caps (256 and 128 per address, the three stream
    endpoints together) a stream request is answered 503
    `too_many_sessions` with `Retry-After`. A WebSocket session that stays
    without a subscription for the subscribe timeout (30 s) is closed with
    1008.

    **Errors** are `{"error": {"code", "message"}}`: `code` is stable and
    machine-readable, `message` says what to fix. A 5xx is a bug.

    | status | code | when |
    |---|---|---|
    | 400 | `invalid_request` | malformed JSON, wrong types, unknown or missing keys, non-finite numbers, bad values (a finger, joint or link that does not exist, …), a bad path or query parameter |
    | 401 | `unauthorized` | missing or wrong token; a `token` query parameter on a route that takes the header |
    | 408 | `body_timeout` | the request body paused longer than the body timeout |
    | 404 | `not_found`, `unknown_route` | unknown id; unknown route |
    | 405 | `method_not_allowed` | the route exists, the method does not |
    | 409 | `conflict`, `not_enabled`, `estopped`, `actuator_fault`, `read_only`, `job_finished`, `busy`, `not_calibrated`, `sim_only`, `needs_arm`, `too_many_recordings`, `recording_finished`, `recording_active` | the daemon's state forbids the request |
    | 413 | `payload_too_large` | body larger than the limit: 16 MiB for `/v1/compute/*` and `POST /v1/calibrations`, 1 MiB elsewhere |
    | 415 | `unsupported_media_type` | a body that is not `application/json` |
    | 422 | `unsolvable` | a well-formed body whose data admit no answer (a singular least-squares fit, a failed clock sync, no excitation, a singular stiffness, a shape fit that does not converge to a bounded shape) |
    | 503 | `too_many_connections`, `too_many_sessions` | a cap on open connections or stream sessions is reached (with `Retry-After`, s) |

    The command line prints the same `code: message` on standard error and
    exits with status 1.

    **Jobs** run on the daemon, one state machine each
    (queued → running → succeeded | failed | cancelled), persisted; one
    runs at a time (the hand has one arm and one tendon), the rest wait in
    order. In simulation the simulated arm moves the hand and the simulated
    tracker gives calibration truth; with real hardware a calibration job records
    the sensors and waits for tracker data posted to
    `POST /v1/jobs/{id}/truth`, the arm's controller feeds the hand pose
    with `PUT /v1/hand/pose`, and trace and localize jobs, which drive the
    arm, are refused (409 `needs_arm`; record the motion and use
    `/v1/compute/*`). Motion jobs (calibration in simulation, trace,
    localize, grasp) need the hand enabled and hold a lease: a motion job is
    cancelled (message `lease expired`) when nobody renews it with
    `GET /v1/jobs/{id}` or `POST /v1/jobs/{id}/renew` for `lease_s` seconds
    (default 30 s), so a client that dies does not leave the hand moving.
servers:
  - url: http://127.0.0.1:7400
    description: a local daemon (loopback)
security:
  - bearerAuth: []
tags:
  - name: meta
    description: Health, metrics, this document and its viewer.
  - name: hand
    description: The hand's state, commands and pose.
  - name: model
    description: The hand model (geometry, joints, stiffness, sensors).
  - name: calibrations
    description: Stored joint-sensor calibrations.
  - name: jobs
    description: Long-running operations on the hand (calibration, tare, trace, localize, grasp).
  - name: estimates
    description: The newest estimate of the live pipeline.
  - name: compute
    description: Stateless computations on recorded data.
  - name: recordings
    description: Recordings of the bus (candump logs) and of the estimates (MCAP).
paths:
  /v1/health:
    get:
      tags: [meta]
      operationId: getHealth
      summary: Liveness, version and bus source
      description: Never needs a token.
      security: []
      responses:
        '200':
          description: The daemon is up.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Health'
  /v1/hand:
    get:
      tags: [hand]
      operationId: getHand
      summary: The hand's state, bus health, fingers, active calibrations and actuator
      responses:
        '200':
          $ref: '#/components/responses/Hand'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/hand/enable:
    post:
      tags: [hand]
      operationId: enableHand
      summary: Enable the tendon motor
      description: |
        Asks the hand to enable its motor (motion jobs need it). Refused
        while the hand is emergency-stopped (`estopped`; recover first) or
        when the source cannot command the hand (`read_only`, replay).
      responses:
        '200':
          $ref: '#/components/responses/Hand'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
          description: |
            The hand is emergency-stopped (`estopped`), its actuator stopped on
            a fault (`actuator_fault`: recover first), or the source is
            read-only (`read_only`).
  /v1/hand/disable:
    post:
      tags: [hand]
      operationId: disableHand
      summary: Disable the tendon motor
      responses:
        '200':
          $ref: '#/components/responses/Hand'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/hand/estop:
    post:
      tags: [hand]
      operationId: estopHand
      summary: Emergency stop
      description: |
        Always accepted: stops the motor at once, puts the hand in
        `estopped` and cancels every running motion job. `recover` clears
        it.
      responses:
        '200':
          $ref: '#/components/responses/Hand'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/hand/recover:
    post:
      tags: [hand]
      operationId: recoverHand
      summary: Clear an emergency stop or a fault
      description: Clears `estopped` or `fault`; the hand comes back `disabled` (enable it again to move).
      responses:
        '200':
          $ref: '#/components/responses/Hand'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/hand/pose:
    put:
      tags: [hand]
      operationId: putHandPose
      summary: Feed the arm's current hand pose (real arms)
      description: |
        With real hardware the arm's controller sends `world_T_hand`, the
        pose of the hand in world (m), as often as it can, best with `t`,
        the time the arm was at it. The live pipeline keeps the poses of the
        last second and takes, for each sensor sample, the pose at the
        sample's time: interpolated between the poses around it (position
        linearly, orientation by slerp); past the newest, extrapolated with
        the last two poses' velocity for at most 50 ms and then held. Each
        estimate says how far its pose was from a known one
        (`quality.pose_age_s`) and whether it was extrapolated
        (`quality.pose_extrapolated`). Without `t` a pose is stamped when it
        arrives. The newest pose's age is `hand_pose_age_s` in
        `GET /v1/hand`. In simulation the simulated arm owns the pose and
        the request is refused (409).
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PoseBody'
            example:
              position: [0.25, 0.0, 0.15]
              orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
              t: 1767225600.125
      responses:
        '200':
          description: The pose received.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/HandPose'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The simulated arm owns the pose (in simulation), or the source is read-only.
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
  /v1/model:
    get:
      tags: [model]
      operationId: getModel
      summary: The current hand model
      responses:
        '200':
          $ref: '#/components/responses/Model'
        '401':
          $ref: '#/components/responses/Unauthorized'
    put:
      tags: [model]
      operationId: putModel
      summary: Replace the hand model
      description: |
        Validates and installs a whole hand model (see `HandModel`); the live
        pipeline and the compute endpoints use it from then on. Refused
        while a job is running (`busy`).
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/HandModel'
      responses:
        '200':
          $ref: '#/components/responses/Model'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
          description: A job is running (`busy`).
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
  /v1/model/urdf:
    get:
      tags: [model]
      operationId: getModelUrdf
      summary: The current hand model as URDF
      description: |
        The current hand model as a URDF document (robot name `handd`).
        The root link `hand` is the hand frame; the link
        `{finger}_{link}` is exactly handd's link frame, with the link's
        box as its visual and collision geometry. Each compliant joint is
        three revolute joints `{finger}_{link}_x`, `_y`, `_z` about x, y
        and z, in that order, joined by massless links
        `{finger}_{link}_x_link` and `_y_link`: a deflection θ is the
        joint positions (a, b, c) with Rx(a)·Ry(b)·Rz(c) = exp([θ]×) (the
        intrinsic X-Y-Z Euler angles of the deflection, zero at rest), so
        a URDF tool's forward kinematics equals handd's. Each joint's
        stiffness K (N·m/rad, rest frame, row by row) is the text of a
        `<handd:stiffness>` in a `<handd:compliant_joint>` element
        (namespace `urn:handd:urdf`), which URDF parsers skip. A model
        whose names collide once joined (finger `a` link `b_c` and finger
        `a_b` link `c`) has no URDF: 409 `conflict`, naming the field.
      responses:
        '200':
          description: The URDF document.
          content:
            application/xml:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The model's names collide in URDF (`conflict`).
  /v1/calibrations:
    get:
      tags: [calibrations]
      operationId: listCalibrations
      summary: Every stored calibration
      responses:
        '200':
          description: The stored calibrations, from calibration jobs and uploads.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CalibrationList'
        '401':
          $ref: '#/components/responses/Unauthorized'
    post:
      tags: [calibrations]
      operationId: uploadCalibration
      summary: Fit a calibration from an uploaded recording and store it
      description: |
        The body is a `POST /v1/compute/calibration` request plus the
        `finger` and `joint` it calibrates. The fit is stored with
        `source: upload`, not active; activate it with
        `POST /v1/calibrations/{id}/activate`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CalibrationUpload'
            examples:
              paper_features:
                $ref: '#/components/examples/CalibrationUpload'
      responses:
        '201':
          description: The stored calibration (`active` false).
          headers:
            Location:
              description: The calibration's URL, `/v1/calibrations/{id}`.
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CalibrationRecord'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Unsolvable'
  /v1/calibrations/{id}:
    parameters:
      - $ref: '#/components/parameters/CalibrationId'
    get:
      tags: [calibrations]
      operationId: getCalibration
      summary: One stored calibration
      responses:
        '200':
          $ref: '#/components/responses/CalibrationRecord'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
  /v1/calibrations/{id}/activate:
    parameters:
      - $ref: '#/components/parameters/CalibrationId'
    post:
      tags: [calibrations]
      operationId: activateCalibration
      summary: Make a stored calibration the active one of its joint
      description: |
        The live pipeline applies it to its finger's joint from now on; the
        joint's previously active calibration is deactivated. The choice
        survives restarts.
      responses:
        '200':
          $ref: '#/components/responses/CalibrationRecord'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The calibration's finger or joint is not in the current model, or it does not fit its sensors (`conflict`).
  /v1/jobs:
    post:
      tags: [jobs]
      operationId: createJob
      summary: Start a job
      description: |
        Queues a job and answers at once with its id; follow it with
        `GET /v1/jobs/{id}` (which also renews a motion job's lease). Motion
        jobs (calibration in simulation, trace, localize, grasp) need the
        hand enabled (409 `not_enabled`) and its actuator not faulted (409
        `actuator_fault`); one whose hand's actuator stops on a fault while
        it runs fails with `actuator_fault`. Unknown keys are refused.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/JobRequest'
            examples:
              calibration:
                summary: Calibrate finger 0's base joint for 10 s and activate the fit
                value: {kind: calibration, finger: 0, joint: 0, duration_s: 10, features: paper, activate: true, lease_s: 30}
              tare:
                summary: Rest voltages of every finger over 1 s
                value: {kind: tare, duration_s: 1}
              trace:
                summary: Trace the 127 mm cylinder of the default scene three times
                value: {kind: trace, finger: 0, target: {kind: cylinder, center: [0.3, 0.0, 0.1], axis: [0.0, 0.0, 1.0], radius: 0.0635}, passes: 3, depth: 0.0125, speed: 0.04, lease_s: 30}
              localize:
                summary: Touch the cylinder's side moving along +y and localise the contact
                value: {kind: localize, finger: 0, approach: {point: [0.3, -0.0635, 0.1], direction: [0.0, 1.0, 0.0]}, perturbations: 2, lease_s: 30}
              grasp:
                summary: Close the hand up to 5 N of tendon tension and hold for 2 s
                value: {kind: grasp, speed: 0.005, current_max: 1.0, hold_s: 2.0, lease_s: 30}
      responses:
        '202':
          description: The job is queued.
          headers:
            Location:
              description: The job's URL, `/v1/jobs/{id}`.
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobAccepted'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
          description: |
            The daemon's state forbids the job: a motion job while the hand
            is not enabled (`not_enabled`), emergency-stopped
            (`estopped`) or its actuator stopped on a fault
            (`actuator_fault`: recover, then enable); a trace or localize job without the simulated arm
            (`needs_arm`); the job runner is not accepting jobs (`busy`).
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
    get:
      tags: [jobs]
      operationId: listJobs
      summary: Jobs, newest first
      parameters:
        - name: status
          in: query
          required: false
          description: Only jobs in this state.
          schema:
            $ref: '#/components/schemas/JobStatus'
        - name: kind
          in: query
          required: false
          description: Only jobs of this kind.
          schema:
            $ref: '#/components/schemas/JobKind'
        - name: limit
          in: query
          required: false
          description: At most this many jobs.
          schema:
            type: integer
            minimum: 1
            maximum: 1000
            default: 100
      responses:
        '200':
          description: The jobs that match, newest first.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobList'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/jobs/{id}:
    parameters:
      - $ref: '#/components/parameters/JobId'
    get:
      tags: [jobs]
      operationId: getJob
      summary: One job (renews its lease)
      description: Reading a running motion job renews its lease.
      responses:
        '200':
          $ref: '#/components/responses/Job'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
  /v1/jobs/{id}/cancel:
    parameters:
      - $ref: '#/components/parameters/JobId'
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a queued or running job
      description: A motion job stops the motion it started; the job ends `cancelled`.
      responses:
        '200':
          $ref: '#/components/responses/Job'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The job has already finished (`job_finished`).
  /v1/jobs/{id}/renew:
    parameters:
      - $ref: '#/components/parameters/JobId'
    post:
      tags: [jobs]
      operationId: renewJob
      summary: Renew a job's lease
      description: Restarts the `lease_s` countdown of a motion job (harmless for other jobs).
      responses:
        '200':
          $ref: '#/components/responses/Job'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The job has already finished (`job_finished`).
  /v1/jobs/{id}/truth:
    parameters:
      - $ref: '#/components/parameters/JobId'
    post:
      tags: [jobs]
      operationId: postJobTruth
      summary: Tracker truth for a hardware calibration job
      description: |
        With real hardware a calibration job records the joint's sensors
        for `duration_s` and then waits for the tracker's readings of the
        same motion; posting them lets it fit and finish. It waits at most
        10 minutes. Times `t` are Unix seconds, like the daemon's sample
        times, and may be off by up to 1 s (the tracker's own clock): the
        job finds the offset from the sharp pull at the start, as
        `sync: auto` does, and fits on the motion after the first second.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TruthUpload'
            example:
              truth:
                - {"t": 1797000000.00, "angles": [0.0, 0.0, 0.0]}
                - {"t": 1797000000.01, "angles": [0.0, -0.02, 0.0]}
                - {"t": 1797000000.02, "angles": [0.001, -0.04, 0.0]}
                - {"t": 1797000000.03, "angles": [0.001, -0.06, 0.001]}
                - {"t": 1797000000.04, "angles": [0.002, -0.08, 0.001]}
                - {"t": 1797000000.05, "angles": [0.002, -0.1, 0.001]}
                - {"t": 1797000000.06, "angles": [0.002, -0.08, 0.001]}
                - {"t": 1797000000.07, "angles": [0.001, -0.06, 0.001]}
                - {"t": 1797000000.08, "angles": [0.001, -0.04, 0.0]}
                - {"t": 1797000000.09, "angles": [0.0, -0.02, 0.0]}
      responses:
        '200':
          $ref: '#/components/responses/Job'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
          description: |
            The job has finished (`job_finished`), or (`conflict`) it is
            not running, is not a calibration job with real hardware (in
            simulation the simulated tracker provides the truth), or has its
            tracker data already.
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
  /v1/estimates/latest:
    get:
      tags: [estimates]
      operationId: getLatestEstimates
      summary: The newest estimate of every finger
      description: |
        The same estimate messages the streams carry, one
        per finger in model order, `null` for a finger with none yet.
      responses:
        '200':
          description: One estimate (or `null`) per finger.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LatestEstimates'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/estimates/stream:
    get:
      tags: [estimates]
      operationId: streamEstimates
      summary: Live messages as Server-Sent Events
      description: |
        The messages of `/v1/stream` (`api/asyncapi.yaml`) as
        Server-Sent Events, for curl and languages without a WebSocket
        client: each message is an event named after its topic, with its
        `seq` as the event id and the message envelope
        `{"topic","finger","seq","t","data"}` as data. A client that falls
        behind gets an event `dropped` (`{"op":"dropped","topic","finger","count"}`).
        A `: keepalive` comment comes every 15 s. The stream does not end
        by itself.
      parameters:
        - name: fingers
          in: query
          description: Comma-separated finger indices (default all), e.g. `0,2`.
          schema:
            type: string
            pattern: '^[0-9]+(,[0-9]+)*$'
        - name: rate_hz
          in: query
          description: |
            Rate of the per-sample topics, Hz (default the sensor rate, 1000).
            The stream takes every k-th sample, k = round(1000 / rate_hz), and
            numbers the messages it sends consecutively.
          schema:
            type: number
            exclusiveMinimum: 0
            maximum: 1000
        - name: topics
          in: query
          description: Comma-separated topics (default `estimate`) of estimate, joints, raw, status, job, sim_truth (the simulated hand only).
          schema:
            type: string
            pattern: '^(estimate|joints|raw|status|job|sim_truth)(,(estimate|joints|raw|status|job|sim_truth))*$'
      responses:
        '200':
          description: |
            The event stream. `schema` describes one event as a Server-Sent
            Events parser reads it (the OpenAPI 3.1 reading of an event
            stream's schema, which OpenAPI 3.2 names `itemSchema`).
          content:
            text/event-stream:
              schema:
                $ref: '#/components/schemas/StreamEvent'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '503':
          $ref: '#/components/responses/TooManySessions'
  /v1/stream:
    get:
      tags: [estimates]
      operationId: stream
      summary: Live messages over a WebSocket (JSON)
      description: |
        The WebSocket stream of live messages, described in full by
        `api/asyncapi.yaml` and the JSON Schemas in `api/schemas/`. Send
        `{"op":"subscribe","topics":["estimate"],"fingers":[0],"rate_hz":100}`;
        receive `{"topic","finger","seq","t","data"}` messages (several may
        come in one frame as a JSON array), `dropped` notices when the client
        fell behind, and answers to `publish` (the hand pose) and `command`
        (`estop`, `enable`, `disable`, `recover`). A plain HTTP request gets
        426. Browsers pass the token as `?token=`.
      responses:
        '101':
          description: Switching to the WebSocket protocol.
        '401':
          $ref: '#/components/responses/Unauthorized'
        '426':
          description: Not a WebSocket upgrade request.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '503':
          $ref: '#/components/responses/TooManySessions'
  /v1/sim/faults:
    post:
      tags: [hand]
      operationId: injectFault
      summary: Inject a fault into the simulated hand (simulation only)
      description: |
        Starts a fault at once, for `duration_s` (at most 10 s): `silent`
        (one finger's sensor node sends nothing; reported stale within
        50 ms), `bus_off` (the hand sends and hears nothing: an enabled
        actuator stops on the lapsed host heartbeat), `corrupt` (each step's
        frames corrupted with `probability`), `drop` (each sample lost with
        `probability`), `stuck` (one sensor of a finger repeats its last
        count; the daemon lists it in `quality.stuck_sensors` within 50 ms
        of its joint moving). The answer gives the window in Unix time (the
        estimates' clock). 409 `sim_only` on a real or replayed bus.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/FaultRequest'
            example:
              kind: silent
              finger: 1
              duration_s: 0.3
      responses:
        '202':
          description: Injected.
          content:
            application/json:
              schema:
                type: object
                required: [kind, duration_s, from, to, hand_from_t]
                properties:
                  kind:
                    type: string
                    enum: [silent, bus_off, corrupt, drop, stuck]
                  finger:
                    type: integer
                  sensor:
                    type: integer
                  probability:
                    type: number
                  duration_s:
                    type: number
                  from:
                    type: number
                    description: Unix time the fault starts, s.
                  to:
                    type: number
                    description: Unix time the fault ends, s.
                  hand_from_t:
                    type: number
                    description: The hand's own clock at the start, s.
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          description: Not the simulated hand (code `sim_only`).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
  /v1/sim/arm:
    get:
      tags: [hand]
      operationId: getSimArm
      summary: The simulated arm's hand pose and whether a client's motion is under way (simulation only)
      responses:
        '200':
          description: The arm now.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SimArm'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          description: Not the simulated hand (code `sim_only`).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
    post:
      tags: [hand]
      operationId: moveSimArm
      summary: Move the simulated arm through waypoints (simulation only)
      description: |
        Moves the hand from its pose now through the waypoints in order:
        each segment moves the position linearly and the orientation by
        slerp over its `duration_s`. A new request replaces the rest of the
        current motion. Needs the hand enabled (409 `not_enabled`) and not
        emergency-stopped (409 `estopped`); 409 `busy` while a motion job
        drives the arm; e-stop and disable stop the arm where it is. 409
        `sim_only` on a real or replayed bus.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [waypoints]
              properties:
                waypoints:
                  type: array
                  minItems: 1
                  maxItems: 1000
                  items:
                    type: object
                    additionalProperties: false
                    required: [pose, duration_s]
                    properties:
                      pose:
                        $ref: '#/components/schemas/Pose'
                      duration_s:
                        type: number
                        exclusiveMinimum: 0
                        maximum: 600
            example:
              waypoints:
                - pose: {position: [0.0, 0.0, 0.01], orientation: {x: 0, y: 0, z: 0, w: 1}}
                  duration_s: 0.5
                - pose: {position: [0.0, 0.0, 0.0], orientation: {x: 0, y: 0, z: 0, w: 1}}
                  duration_s: 0.5
      responses:
        '202':
          description: The motion started.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SimArm'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          description: Not the simulated hand (`sim_only`), a motion job drives the arm (`busy`), the hand is not enabled (`not_enabled`) or emergency-stopped (`estopped`).
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
  /:
    get:
      tags: [meta]
      operationId: getDashboard
      summary: The dashboard (a web page; no token needed for the page itself)
      description: |
        The live dashboard, embedded in the daemon: plots, the fingers in
        their plane of flexion with contact and force, hand and bus status,
        the calibration in use, jobs and the emergency stop. It uses only
        this API and `/v1/stream`; with a token configured it asks for it.
      security: []
      responses:
        '200':
          description: The page.
          content:
            text/html:
              schema:
                type: string
  /dashboard/{file}:
    get:
      tags: [meta]
      operationId: getDashboardAsset
      summary: A dashboard asset (`app.js`, `style.css`)
      security: []
      parameters:
        - name: file
          in: path
          required: true
          schema:
            type: string
      responses:
        '200':
          description: The asset.
          content:
            text/javascript:
              schema:
                type: string
            text/css:
              schema:
                type: string
        '404':
          description: No such asset.
  /foxglove:
    get:
      tags: [estimates]
      operationId: foxglove
      summary: Live data for Foxglove / Lichtblick (Foxglove WebSocket protocol)
      description: |
        The Foxglove WebSocket protocol (subprotocols `foxglove.sdk.v1` and
        `foxglove.websocket.v1`): `serverInfo`, an `advertise` of the
        channels (`/finger{i}/estimate`, `/finger{i}/joints`,
        `/finger{i}/contact`, `/tf` as `foxglove.FrameTransforms`, `/status`,
        `/job`; JSON with JSON Schema), then binary MessageData frames for
        each subscription. Browsers pass the token as `?token=`. A request
        without one of the subprotocols gets 400; a plain HTTP request 426.
      responses:
        '101':
          description: Switching to the WebSocket protocol.
        '400':
          description: No supported subprotocol was asked for.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '426':
          description: Not a WebSocket upgrade request.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Error'
        '503':
          $ref: '#/components/responses/TooManySessions'
  /v1/recordings:
    post:
      tags: [recordings]
      operationId: startRecording
      summary: Start a recording
      description: |
        Starts recording to a file in `<data_dir>/recordings/`, for
        `duration_s` seconds or until `POST /v1/recordings/{id}/stop` (or the
        daemon stops; the file is completed either way).

        - `candump`: every frame on the bus, received and sent, in
          `candump -l` format (`(1436509052.249713) can0 044#2A366C2BBA`);
          replay it with `handd --replay FILE`.
        - `mcap`: a whole session as MCAP: channels `/finger{i}/estimate`
          (the estimate as `GET /v1/estimates/latest` gives it),
          `/finger{i}/joints` (`{"finger","sync","joints"}`, rad) and `/job`
          (a job record on every change), JSON messages with a `jsonschema`
          schema each, log time = the estimate's `t`; and `/session` (CBOR):
          the state the estimates began in (model, calibrations, tares,
          settings, the pipeline's running state), then every raw CAN frame
          with its receive time, every decoded sample, actuator report, hand
          pose, calibration, tare and model change, in the order applied.
          `handd replay FILE` recomputes the estimates from it exactly;
          `handd --replay FILE` serves it. Foxglove and the `mcap` Python
          package read it.

        At most 4 recordings run at once (409 `too_many_recordings`). The
        recorder never slows the bus: what it cannot keep up with is counted
        in `lost`. Unknown keys are refused.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/RecordingRequest'
            examples:
              candump:
                summary: The bus for 10 s
                value: {kind: candump, duration_s: 10}
              mcap:
                summary: The estimates until stopped
                value: {kind: mcap}
      responses:
        '201':
          description: The recording has started.
          headers:
            Location:
              description: The recording's URL, `/v1/recordings/{id}`.
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Recording'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '409':
          $ref: '#/components/responses/Conflict'
          description: Four recordings are running already (`too_many_recordings`).
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
    get:
      tags: [recordings]
      operationId: listRecordings
      summary: Recordings, newest first
      description: A running recording shows its counts so far.
      responses:
        '200':
          description: Every recording, newest first.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/RecordingList'
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/recordings/{id}:
    parameters:
      - $ref: '#/components/parameters/RecordingId'
    get:
      tags: [recordings]
      operationId: getRecording
      summary: One recording
      responses:
        '200':
          $ref: '#/components/responses/Recording'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
  /v1/recordings/{id}/stop:
    parameters:
      - $ref: '#/components/parameters/RecordingId'
    post:
      tags: [recordings]
      operationId: stopRecording
      summary: Stop a recording
      description: Answers the final record once the file is complete.
      responses:
        '200':
          $ref: '#/components/responses/Recording'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The recording has already stopped (`recording_finished`).
  /v1/recordings/{id}/file:
    parameters:
      - $ref: '#/components/parameters/RecordingId'
    get:
      tags: [recordings]
      operationId: getRecordingFile
      summary: Download a recording's file
      description: |
        The file, streamed, as an attachment: `text/plain` for a candump log,
        `application/x-mcap` for MCAP. A recording that was interrupted by a
        crash (`failed`, `interrupted`) still has its file (an MCAP without
        its summary).
      responses:
        '200':
          description: The file.
          headers:
            Content-Disposition:
              description: '`attachment; filename="recording-<id>.log"` (or `.mcap`).'
              schema:
                type: string
          content:
            text/plain:
              schema:
                type: string
            application/x-mcap:
              schema:
                type: string
                format: binary
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '404':
          $ref: '#/components/responses/NotFound'
        '409':
          $ref: '#/components/responses/Conflict'
          description: The recording is still recording (`recording_active`); stop it first.
  /metrics:
    get:
      tags: [meta]
      operationId: getMetrics
      summary: Prometheus metrics
      description: |
        The Prometheus text exposition format (`text/plain; version=0.0.4`):
        the bus, sensors, pipeline and streams; jobs by status; HTTP
        responses by status class (1xx–5xx; a WebSocket upgrade is 1xx);
        open connections and stream sessions, refusals at the caps and
        timeouts.
      responses:
        '200':
          description: Counters and gauges of the bus, pipeline, jobs and HTTP server.
          content:
            text/plain:
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
  /openapi.yaml:
    get:
      tags: [meta]
      operationId: getOpenapi
      summary: This document
      responses:
        '200':
          description: The OpenAPI 3.1 description of the daemon.
          content:
            application/yaml:
              schema:
                type: object
        '401':
          $ref: '#/components/responses/Unauthorized'
  /docs:
    get:
      tags: [meta]
      operationId: getDocs
      summary: Swagger UI for this document
      description: The interactive viewer (swagger-ui); it redirects to `/docs/` and serves its files under it.
      responses:
        '200':
          description: The viewer's page.
          content:
            text/html:
              schema:
                type: string
        '303':
          description: Redirect to `/docs/`.
          headers:
            Location:
              description: '`/docs/`'
              schema:
                type: string
        '401':
          $ref: '#/components/responses/Unauthorized'
  /v1/compute/calibration:
    post:
      tags: [compute]
      operationId: computeCalibration
      summary: Fit a joint's sensor calibration (paper eq. 1–2)
      description: |
        Fits `θ = A · φ(V − V_rest)` by least squares to sensor voltages
        (V, sensor clock) and tracker truth (rad, tracker clock), after an
        optional clock sync. Truth is resampled (linearly) onto the sample
        times; samples outside the (shifted) truth span are dropped. The
        answer is the calibration report and, under `calibration`, the fitted
        calibration ready to store. Command line: `handd compute calibration`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/CalibrationRequest'
            examples:
              paper_features:
                summary: Two hall sensors, 16 samples at 100 Hz, clocks already aligned
                value:
                  rest: [2.5, 2.5]
                  features: paper
                  sync: none
                  samples:
                    - {"t": 0.0, "v": [2.5, 2.6351]}
                    - {"t": 0.01, "v": [2.5958, 2.5964]}
                    - {"t": 0.02, "v": [2.6816, 2.5548]}
                    - {"t": 0.03, "v": [2.7483, 2.5114]}
                    - {"t": 0.04, "v": [2.7891, 2.4678]}
                    - {"t": 0.05, "v": [2.7996, 2.4251]}
                    - {"t": 0.06, "v": [2.7787, 2.3847]}
                    - {"t": 0.07, "v": [2.7286, 2.3479]}
                    - {"t": 0.08, "v": [2.6547, 2.3157]}
                    - {"t": 0.09, "v": [2.5645, 2.2891]}
                    - {"t": 0.1, "v": [2.4675, 2.2689]}
                    - {"t": 0.11, "v": [2.374, 2.2558]}
                    - {"t": 0.12, "v": [2.2937, 2.2502]}
                    - {"t": 0.13, "v": [2.2349, 2.2522]}
                    - {"t": 0.14, "v": [2.2039, 2.2618]}
                    - {"t": 0.15, "v": [2.204, 2.2786]}
                  truth:
                    - {"t": 0.0, "angles": [0.040653, 0.079235, -0.002519]}
                    - {"t": 0.01, "angles": [0.077791, 0.020791, 0.002955]}
                    - {"t": 0.02, "angles": [0.109547, -0.032567, 0.008014]}
                    - {"t": 0.03, "angles": [0.13073, -0.078547, 0.012188]}
                    - {"t": 0.04, "angles": [0.138228, -0.116211, 0.015109]}
                    - {"t": 0.05, "angles": [0.130458, -0.145373, 0.016534]}
                    - {"t": 0.06, "angles": [0.107479, -0.165254, 0.016374]}
                    - {"t": 0.07, "angles": [0.070635, -0.17441, 0.014703]}
                    - {"t": 0.08, "angles": [0.02283, -0.171555, 0.011761]}
                    - {"t": 0.09, "angles": [-0.031399, -0.156337, 0.007888]}
                    - {"t": 0.1, "angles": [-0.085934, -0.130568, 0.003531]}
                    - {"t": 0.11, "angles": [-0.134385, -0.098185, -0.00082]}
                    - {"t": 0.12, "angles": [-0.171827, -0.06442, -0.004695]}
                    - {"t": 0.13, "angles": [-0.195583, -0.034617, -0.007685]}
                    - {"t": 0.14, "angles": [-0.204815, -0.013099, -0.009474]}
                    - {"t": 0.15, "angles": [-0.199703, -0.002446, -0.009882]}
      responses:
        '200':
          description: The fitted calibration and its errors on the data.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/CalibrationAnswer'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Unsolvable'
  /v1/compute/force:
    post:
      tags: [compute]
      operationId: computeForce
      summary: Contact force from joint deflections and a contact point (paper §5)
      description: |
        Solves `(c − p_j) × F = R_j · K_j θ_j` for every joint j proximal to
        the contacted link, in least squares, for the force F (N, world) the
        object applies to the finger at the contact point c. With one joint in
        the chain the component of F along the lever `c − p_j` is
        unobservable; its axis is reported in `unobservable` and F has no
        component along it. Command line: `handd compute force`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ForceRequest'
            examples:
              distal_tip:
                summary: Finger 0 pushed back 0.16 rad at the base, contact at the distal tip
                value:
                  finger: 0
                  joints: [[0.0, -0.16, 0.0], [0.0, -0.02, 0.0]]
                  hand_pose:
                    position: [0.25, 0.0, 0.15]
                    orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
                  contact:
                    link: distal
                    point: [0.045, 0.0, -0.007]
      responses:
        '200':
          description: The estimated contact force.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ForceAnswer'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Unsolvable'
  /v1/compute/localize:
    post:
      tags: [compute]
      operationId: computeLocalize
      summary: Localise a single contact from two or more readings (paper §4)
      description: |
        Algorithm 4.1.1: for every tuple of faces (one per reading) project
        the face planes to world, apply the conditioning test, intersect the
        planes (a point or a line), apply the extent test (a line is clipped
        to a segment) and the minimum-energy test (one contact force must
        explain every joint's deflection and press into the face). Candidates
        are ranked: consistent ones by `score`, then rejected ones. Positions
        are world, m. Command line: `handd compute localize`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/LocalizeRequest'
            examples:
              two_readings:
                summary: Proximal pad pressed, hand tilted by about 5.7° between readings
                value:
                  finger: 0
                  faces: ['proximal:-z', 'proximal:+z', 'distal:-z']
                  readings:
                    - hand_pose:
                        position: [0.0, 0.0, 0.0]
                        orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
                      joints: [[0.0, -0.1, 0.0], [0.0, 0.0, 0.0]]
                    - hand_pose:
                        position: [0.0, 0.0, 0.0]
                        orientation: {x: 0.0, y: 0.05, z: 0.0, w: 0.99875}
                      joints: [[0.0, -0.14, 0.0], [0.0, 0.0, 0.0]]
      responses:
        '200':
          description: The ranked candidates and the index of the best one.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/Localization'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Unsolvable'
  /v1/compute/trace:
    post:
      tags: [compute]
      operationId: computeTrace
      summary: Detect contact along a recorded drag and trace the surface (paper §3)
      description: |
        Runs the contact detector (a trailing running average of one joint's
        deflection, thresholded per axis) over the samples and, for every
        sample in contact, puts the contact at the finger's `tip` through the
        kinematic chain (world, m). Optionally fits a circle about a known
        axis or a free cylinder to the traced points. Command line:
        `handd compute trace`.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/TraceRequest'
            examples:
              cylinder_arc:
                summary: Finger 0 dragged over a cylinder of 63.5 mm radius, circle fit about z
                value:
                  finger: 0
                  window: 3
                  fit: circle
                  axis: [0.0, 0.0, 1.0]
                  samples:
                    - {"t": 0.0, "hand_pose": {"position": [0.13066, -0.04377, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, 0, 0], [0, 0, 0]]}
                    - {"t": 0.001, "hand_pose": {"position": [0.12965, -0.04009, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, 0, 0], [0, 0, 0]]}
                    - {"t": 0.002, "hand_pose": {"position": [0.12885, -0.03637, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.003, "hand_pose": {"position": [0.12828, -0.0326, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.004, "hand_pose": {"position": [0.12794, -0.02881, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.005, "hand_pose": {"position": [0.12783, -0.025, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.006, "hand_pose": {"position": [0.12794, -0.02119, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.007, "hand_pose": {"position": [0.12828, -0.0174, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.008, "hand_pose": {"position": [0.12885, -0.01363, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
                    - {"t": 0.009, "hand_pose": {"position": [0.12965, -0.00991, 0.11139], "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}, "joints": [[0, -0.16, 0], [0, 0, 0]]}
      responses:
        '200':
          description: Contact flags, traced points and the optional fit.
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/TraceAnswer'
        '400':
          $ref: '#/components/responses/InvalidRequest'
        '401':
          $ref: '#/components/responses/Unauthorized'
        '413':
          $ref: '#/components/responses/PayloadTooLarge'
        '415':
          $ref: '#/components/responses/UnsupportedMediaType'
        '422':
          $ref: '#/components/responses/Unsolvable'
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: |
        The daemon's token (configured at start-up), sent as
        `Authorization: Bearer <token>`. Needed by every request except
        `GET /v1/health` when a token is configured; without one the daemon
        listens on loopback only and needs none. `/v1/stream`, `/foxglove`
        and `/v1/estimates/stream` also take it as a `token` query
        parameter (browsers cannot set headers there); other routes refuse
        a query token.
  parameters:
    JobId:
      name: id
      in: path
      required: true
      description: The job's id.
      schema:
        type: integer
        format: int64
        minimum: 1
    CalibrationId:
      name: id
      in: path
      required: true
      description: The calibration's id.
      schema:
        type: integer
        format: int64
        minimum: 1
    RecordingId:
      name: id
      in: path
      required: true
      description: The recording's id.
      schema:
        type: integer
        format: int64
        minimum: 1
  responses:
    InvalidRequest:
      description: |
        The request is malformed or inconsistent (code `invalid_request`);
        the message names the offending field or parameter.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: invalid_request
              message: 'joints: expected 2 rotation vectors (one per link), got 1'
    Unauthorized:
      description: A token is configured and the request has none or a wrong one (code `unauthorized`).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: unauthorized
              message: 'missing or wrong token: send Authorization: Bearer <token>'
    TooManySessions:
      description: |
        The stream-session cap of the daemon or of the client's address is
        reached (code `too_many_sessions`); retry after `Retry-After`
        seconds.
      headers:
        Retry-After:
          description: Seconds to wait before trying again.
          schema:
            type: integer
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: too_many_sessions
              message: 'the daemon already serves 256 stream sessions, the most it takes; retry later'
    NotFound:
      description: No such id (code `not_found`).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: not_found
              message: 'job 42 does not exist'
    Conflict:
      description: |
        The daemon's state forbids the request. The code says why:
        `conflict`, `not_enabled`, `estopped`, `actuator_fault`, `read_only`,
        `job_finished`, `busy`, `not_calibrated`, `sim_only`, `needs_arm`,
        `too_many_recordings`, `recording_finished` or `recording_active`.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: not_enabled
              message: 'a trace job moves the hand: enable it first (POST /v1/hand/enable)'
    PayloadTooLarge:
      description: |
        The body is larger than the limit (code `payload_too_large`): 16 MiB
        for `/v1/compute/*` and `POST /v1/calibrations`, 1 MiB elsewhere.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: payload_too_large
              message: 'the body is larger than 1048576 bytes'
    UnsupportedMediaType:
      description: The body is not `application/json` (code `unsupported_media_type`).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: unsupported_media_type
              message: 'expected Content-Type: application/json'
    Unsolvable:
      description: |
        The body is well formed but its data admit no answer (code
        `unsolvable`).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Error'
          example:
            error:
              code: unsolvable
              message: 'fit: the points are collinear (seen along the axis, for a circle fit)'
    Hand:
      description: The hand's state after the request.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Hand'
    Model:
      description: The current hand model.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/HandModel'
    CalibrationRecord:
      description: The stored calibration.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/CalibrationRecord'
    Job:
      description: The job.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Job'
    Recording:
      description: The recording.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/Recording'
  examples:
    CalibrationUpload:
      summary: Finger 0, joint 0, two hall sensors, 16 samples at 100 Hz, clocks already aligned
      value:
        finger: 0
        joint: 0
        rest: [2.5, 2.5]
        features: paper
        sync: none
        samples:
          - {"t": 0.0, "v": [2.5, 2.6351]}
          - {"t": 0.01, "v": [2.5958, 2.5964]}
          - {"t": 0.02, "v": [2.6816, 2.5548]}
          - {"t": 0.03, "v": [2.7483, 2.5114]}
          - {"t": 0.04, "v": [2.7891, 2.4678]}
          - {"t": 0.05, "v": [2.7996, 2.4251]}
          - {"t": 0.06, "v": [2.7787, 2.3847]}
          - {"t": 0.07, "v": [2.7286, 2.3479]}
          - {"t": 0.08, "v": [2.6547, 2.3157]}
          - {"t": 0.09, "v": [2.5645, 2.2891]}
          - {"t": 0.1, "v": [2.4675, 2.2689]}
          - {"t": 0.11, "v": [2.374, 2.2558]}
          - {"t": 0.12, "v": [2.2937, 2.2502]}
          - {"t": 0.13, "v": [2.2349, 2.2522]}
          - {"t": 0.14, "v": [2.2039, 2.2618]}
          - {"t": 0.15, "v": [2.204, 2.2786]}
        truth:
          - {"t": 0.0, "angles": [0.040653, 0.079235, -0.002519]}
          - {"t": 0.01, "angles": [0.077791, 0.020791, 0.002955]}
          - {"t": 0.02, "angles": [0.109547, -0.032567, 0.008014]}
          - {"t": 0.03, "angles": [0.13073, -0.078547, 0.012188]}
          - {"t": 0.04, "angles": [0.138228, -0.116211, 0.015109]}
          - {"t": 0.05, "angles": [0.130458, -0.145373, 0.016534]}
          - {"t": 0.06, "angles": [0.107479, -0.165254, 0.016374]}
          - {"t": 0.07, "angles": [0.070635, -0.17441, 0.014703]}
          - {"t": 0.08, "angles": [0.02283, -0.171555, 0.011761]}
          - {"t": 0.09, "angles": [-0.031399, -0.156337, 0.007888]}
          - {"t": 0.1, "angles": [-0.085934, -0.130568, 0.003531]}
          - {"t": 0.11, "angles": [-0.134385, -0.098185, -0.00082]}
          - {"t": 0.12, "angles": [-0.171827, -0.06442, -0.004695]}
          - {"t": 0.13, "angles": [-0.195583, -0.034617, -0.007685]}
          - {"t": 0.14, "angles": [-0.204815, -0.013099, -0.009474]}
          - {"t": 0.15, "angles": [-0.199703, -0.002446, -0.009882]}
  schemas:
    SimArm:
      type: object
      required: [pose, moving]
      properties:
        pose:
          $ref: '#/components/schemas/Pose'
        moving:
          type: boolean
          description: Whether a client's waypoint motion is under way.
    FaultRequest:
      oneOf:
        - type: object
          additionalProperties: false
          required: [kind, finger, duration_s]
          properties:
            kind:
              const: silent
            finger:
              type: integer
              minimum: 0
              maximum: 3
            duration_s:
              type: number
              exclusiveMinimum: 0
              maximum: 10
        - type: object
          additionalProperties: false
          required: [kind, finger, sensor, duration_s]
          properties:
            kind:
              const: stuck
            finger:
              type: integer
              minimum: 0
              maximum: 3
            sensor:
              type: integer
              minimum: 0
              maximum: 3
              description: The sensor's index in the finger's ADC counts (the model's sensor order).
            duration_s:
              type: number
              exclusiveMinimum: 0
              maximum: 10
        - type: object
          additionalProperties: false
          required: [kind, duration_s]
          properties:
            kind:
              const: bus_off
            duration_s:
              type: number
              exclusiveMinimum: 0
              maximum: 10
        - type: object
          additionalProperties: false
          required: [kind, probability, duration_s]
          properties:
            kind:
              enum: [corrupt, drop]
            probability:
              type: number
              minimum: 0
              maximum: 1
            duration_s:
              type: number
              exclusiveMinimum: 0
              maximum: 10
    Error:
      type: object
      description: Every error answer.
      additionalProperties: false
      required: [error]
      properties:
        error:
          type: object
          additionalProperties: false
          required: [code, message]
          properties:
            code:
              type: string
              description: |
                Stable, machine-readable: `invalid_request`, `unauthorized`,
                `not_found`, `unknown_route`, `method_not_allowed`, `payload_too_large`,
                `unsupported_media_type`, `unsolvable`, or for 409 `conflict`,
                `not_enabled`, `estopped`, `actuator_fault`, `read_only`,
                `job_finished`, `busy`, `not_calibrated`, `sim_only`, `needs_arm`.
            message:
              type: string
              description: What is wrong and what to fix, for people.

    # ---- geometry (the wire conventions) ----
    Vec3:
      type: array
      description: A 3-vector `[x, y, z]`; the unit is given where it is used.
      items: {type: number}
      minItems: 3
      maxItems: 3
    Mat3:
      type: array
      description: A 3×3 matrix as an array of 3 rows.
      items: {$ref: '#/components/schemas/Vec3'}
      minItems: 3
      maxItems: 3
    RotationVector:
      $ref: '#/components/schemas/Vec3'
      description: |
        A joint deflection θ = (θx, θy, θz), rad, in the joint's rest frame
        (x twist, y flexion, z abduction); the rotation is `exp([θ]×)`.
    Quat:
      type: object
      description: |
        A unit quaternion in ROS / Foxglove order (dimensionless). Where a
        pose is read from a request its norm must be 1 within 1e-3.
      required: [x, y, z, w]
      properties:
        x: {type: number}
        y: {type: number}
        z: {type: number}
        w: {type: number}
    Pose:
      type: object
      description: |
        A rigid transform: `position` (m) of the child origin in the parent
        frame and `orientation` of the child frame relative to the parent.
      required: [position, orientation]
      properties:
        position:
          $ref: '#/components/schemas/Vec3'
          description: m.
        orientation:
          $ref: '#/components/schemas/Quat'

    # ---- hand model ----
    HandModel:
      type: object
      additionalProperties: false
      description: |
        A whole hand. Validated when received: finite numbers, unit joint
        quaternions (within 1e-3, then normalised), symmetric positive
        definite stiffness, `box.max > box.min` on every axis, `tip` inside
        the box, unique finger and link names (link names without `:`).
      required: [fingers]
      properties:
        fingers:
          type: array
          minItems: 1
          items: {$ref: '#/components/schemas/Finger'}
        actuator:
          $ref: '#/components/schemas/ActuatorLimits'
    Finger:
      type: object
      additionalProperties: false
      required: [name, links]
      properties:
        name:
          type: string
          minLength: 1
        links:
          type: array
          minItems: 1
          description: Links from the base to the tip; requests address a finger by its index in `fingers`.
          items: {$ref: '#/components/schemas/Link'}
        sensors:
          type: array
          description: Hall sensor groups; when omitted (or empty), two sensors on every joint.
          items: {$ref: '#/components/schemas/SensorGroup'}
        tendon:
          $ref: '#/components/schemas/Tendon'
    Link:
      type: object
      additionalProperties: false
      required: [name, joint, box, pad]
      properties:
        name:
          type: string
          minLength: 1
          description: Faces are addressed as `"<link name>:<face>"`, e.g. `"distal:-z"`.
        joint:
          $ref: '#/components/schemas/Joint'
        box:
          $ref: '#/components/schemas/LinkBox'
        pad:
          $ref: '#/components/schemas/Face'
        tip:
          $ref: '#/components/schemas/Vec3'
          description: |
            m, link frame: the point assumed in contact while tracing
            (meaningful on the last link; tracing needs one).
    Joint:
      type: object
      additionalProperties: false
      description: |
        The joint's rest pose in the parent frame (the hand frame for the
        first link, else the previous link's frame) and its flexure
        stiffness.
      required: [position, orientation, stiffness]
      properties:
        position:
          $ref: '#/components/schemas/Vec3'
          description: Pivot, m, parent frame.
        orientation:
          $ref: '#/components/schemas/Quat'
        stiffness:
          $ref: '#/components/schemas/Mat3'
          description: K in τ = K θ, N·m/rad, rows; symmetric positive definite.
    LinkBox:
      type: object
      additionalProperties: false
      description: Axis-aligned box of the link's geometry in its own frame (origin at the joint pivot), m.
      required: [min, max]
      properties:
        min: {$ref: '#/components/schemas/Vec3'}
        max: {$ref: '#/components/schemas/Vec3'}
    Face:
      type: string
      description: A box face, named by its outward normal in the link frame.
      enum: ['+x', '-x', '+y', '-y', '+z', '-z']
    SensorGroup:
      type: object
      additionalProperties: false
      required: [joint, count]
      properties:
        joint:
          type: integer
          minimum: 0
          description: Index of the measured joint (= link) in the finger.
        count:
          type: integer
          minimum: 1
          maximum: 8
          description: Number of hall sensors (voltages) on that joint.
    Tendon:
      type: object
      additionalProperties: false
      required: [moment_arms]
      properties:
        moment_arms:
          type: array
          description: |
            Torque per newton of tendon tension about each joint, in that
            joint's rest frame, m (N·m/N); one vector per joint.
          items: {$ref: '#/components/schemas/Vec3'}
        lag_s:
          type: number
          minimum: 0
          maximum: 10
          default: 0.02
          description: |
            Time constant with which the free finger follows a change of
            tension (the flexures' viscoelastic lag), s; 0 for a finger that
            follows at once.
    ActuatorLimits:
      type: object
      additionalProperties: false
      description: Limits of the single tendon actuator and its motor's tension per ampere; when omitted, 0–0.03 m, 1.5 A, 20 N, 20 N/A.
      required: [position_min, position_max, current_max, tension_max]
      properties:
        position_min:
          type: number
          description: Tendon travel lower limit, m (0 = slack).
        position_max:
          type: number
          description: Tendon travel upper limit, m; greater than `position_min`.
        current_max:
          type: number
          exclusiveMinimum: 0
          description: Largest current command, A.
        tension_max:
          type: number
          exclusiveMinimum: 0
          description: Largest tendon tension, N.
        tension_per_amp:
          type: number
          exclusiveMinimum: 0
          default: 20.0
          description: |
            Tendon tension per ampere of motor current, N/A: the host reads
            the tension from the actuator's reported current with it.

    # ---- calibration ----
    CalibrationRequest:
      type: object
      additionalProperties: false
      description: |
        Sensor voltages and tracker truth of one joint. Unknown keys are
        refused (400); `model` is accepted and ignored. Sample and truth times must be finite and strictly
        increasing; every sample has the same number of voltages.
      required: [samples, truth]
      properties:
        samples:
          type: array
          minItems: 1
          items: {$ref: '#/components/schemas/VoltageSample'}
        truth:
          type: array
          minItems: 2
          items: {$ref: '#/components/schemas/TruthSample'}
        rest:
          type: [array, 'null']
          items: {type: number}
          description: Rest voltages, V, one per sensor; when absent, the mean over the first `rest_window_s` of the samples.
        features:
          $ref: '#/components/schemas/FeatureSpec'
        sync:
          type: string
          enum: [none, auto]
          default: none
          description: |
            `none`: offset 0 s. `auto`: find the clock offset between the two
            streams from the sharp deflection at the start of the recording
            (the paper's string pull) by cross-correlation, polished to the
            offset of least fit residual; when the correlation is weak (the
            motion started at once, with no rest before the pull), the offset
            of least fit residual over ±`max_offset_s` (see `sync_method`).
        rest_window_s:
          type: number
          exclusiveMinimum: 0
          default: 0.2
          description: Length of the rest window at the start of the samples, s.
        sync_window_s:
          type: number
          exclusiveMinimum: 0
          default: 3.0
          description: Span at the start of the recording searched for the sync pulse, s.
        max_offset_s:
          type: number
          exclusiveMinimum: 0
          default: 1.0
          description: 'Bound on |clock offset| searched by `sync: auto`, s.'
        sync_step_s:
          type: number
          exclusiveMinimum: 0
          default: 0.001
          description: Grid step of the sync cross-correlation, s; at most half of `max_offset_s` and of `sync_window_s`.
        model:
          description: Accepted for uniformity with the other requests and ignored (any value).
    VoltageSample:
      type: object
      description: One reading of every sensor on the sensor clock.
      required: [t, v]
      properties:
        t:
          type: number
          description: Time, s (sensor clock).
        v:
          type: array
          minItems: 1
          items: {type: number}
          description: One voltage per sensor, V.
    TruthSample:
      type: object
      description: One tracker reading on the tracker clock.
      required: [t, angles]
      properties:
        t:
          type: number
          description: Time, s (tracker clock).
        angles:
          $ref: '#/components/schemas/RotationVector'
    FeatureSpec:
      description: |
        The feature columns φ (no intercept). `paper` (default): eq. 1 with
        the typo fixed, `[V0, V0², V0³, V1, V1², V1³, V0·V1]`. `cubic`: the
        full third-order expansion in V0, V1 (9 terms). These are for two
        sensors; for a joint with another count they keep their form
        (`paper`: each sensor's Vi, Vi², Vi³, then every Vi·Vj, i < j;
        `cubic`: every monomial of degree 1 to 3; at most 256 features). A
        calibration job whose features read a sensor the joint lacks is
        refused with 400. Or an explicit list (at most 256)
        of monomials in the sensor deflections `V<i> = v[i] − rest[i]` (V),
        e.g. `["V0", "V0^2", "V0*V1", "V1³"]`; factors `V<i>`, `V<i>^<p>`,
        `V<i>²`, `V<i>³` joined by `*` or `·`, sensor index ≤ 255, power ≤ 9.
      default: paper
      oneOf:
        - type: string
          enum: [paper, cubic]
        - type: array
          minItems: 1
          items:
            type: string
            pattern: '^\s*V[0-9]+(\^[0-9]+|²|³)?\s*([*·]\s*V[0-9]+(\^[0-9]+|²|³)?\s*)*$'
    CalibrationAnswer:
      type: object
      description: The calibration report (its fixed keys and extras) and the fitted calibration.
      required: [matrix, features, time_offset_s, condition_number, per_axis, n_samples,
                 rest, rank, method, n_dropped, sync_correlation, calibration]
      properties:
        matrix:
          type: array
          description: A, 3 rows (θx, θy, θz) of one coefficient per feature, rad per feature unit (rad/Vᵏ for a degree-k monomial).
          minItems: 3
          maxItems: 3
          items:
            type: array
            items: {type: number}
        features:
          type: array
          description: Canonical feature names in column order (`V0^2*V1` style).
          items: {type: string}
        time_offset_s:
          type: number
          description: 'Added to truth timestamps to put them on the sensor clock, s (0 for `sync: none`).'
        condition_number:
          type: [number, 'null']
          description: Of the column-scaled design matrix (dimensionless); `null` when singular.
        per_axis:
          type: array
          description: Errors of the fit on the fitted data, for θx, θy, θz.
          minItems: 3
          maxItems: 3
          items: {$ref: '#/components/schemas/AxisError'}
        n_samples:
          type: integer
          minimum: 0
          description: Samples used in the fit (inside the truth span).
        rest:
          type: array
          items: {type: number}
          description: Rest voltages used, V.
        rank:
          type: integer
          minimum: 0
          description: Numerical rank of the design.
        method:
          type: string
          enum: [cholesky, svd, eigen]
          description: How the least-squares system was solved.
        n_dropped:
          type: integer
          minimum: 0
          description: Samples dropped because they lie outside the (shifted) truth span.
        sync_correlation:
          type: [number, 'null']
          description: 'The final correlation of `sync: auto` (dimensionless): the calibration at the offset found against θ, the axes'' Pearson correlations each weighted by the variance of its θ; else `null`.'
        sync_method:
          type: [string, 'null']
          enum: [correlation, residual, null]
          description: |
            How `sync: auto` found the offset, else `null`. `correlation`: the
            start-up pull's activity envelopes cross-correlated, refined on the
            fitted θ̂, then polished to the least fit residual within ±20 ms.
            `residual`: the envelopes correlated weakly (no rest before the
            pull), so the offset is the one of least fit residual over all of
            ±`max_offset_s` (a 10 ms grid refined to 0.1 ms); then
            `sync_correlation` is the mean correlation of that fit's θ̂ with θ.
        fitted_range:
          description: |
            The sensor voltages (relative to `rest`) and angles the fit saw.
            Live readings outside them (with a margin) are flagged
            `quality.out_of_range`. Absent in reports of an older handd.
          oneOf:
            - $ref: '#/components/schemas/FittedRange'
            - type: 'null'
        excitation:
          type: object
          description: |
            Calibration jobs only: whether the recording moved the joint over
            a span wide enough for use on every axis (`per_axis[].wide_enough`).
          required: [covered, narrow_axes, message]
          properties:
            covered: {type: boolean, description: Every axis is wide enough for use.}
            narrow_axes:
              type: array
              items: {type: string, enum: [x, y, z]}
              description: The axes whose span is too narrow for use.
            message: {type: string, description: "The spans reached and what follows, in words."}
            string:
              type: object
              description: |
                Simulated hand only: what the simulated string was sized to
                sweep. It rehearses its pulls on a copy of the finger and
                scales them until each axis of the joint sweeps its target
                (the paper's 20° twist, 40° flexion, 7° abduction), keeping
                every axis of the joint within 1.5 × its target, every axis
                of the finger's other joints within the target, and the
                pulls within 3 N toward the pad and 1.5 N RMS across it.
              required: [target_span_deg, rehearsed_span_deg, pull_toward_pad_n, pull_across_pad_n_rms, limit]
              properties:
                target_span_deg: {type: array, items: {type: number}, minItems: 3, maxItems: 3, description: "Target span per axis (x, y, z), degrees."}
                rehearsed_span_deg: {type: array, items: {type: number}, minItems: 3, maxItems: 3, description: "The span per axis the rehearsal swept, degrees."}
                pull_toward_pad_n: {type: number, description: "The peak pull toward the pad, N."}
                pull_across_pad_n_rms: {type: number, description: "The random pull across the pad, N RMS."}
                limit:
                  description: |
                    Why the rehearsed spans fall short of the target, else
                    `null`. `sweep`: pulling harder would sweep `joint`'s
                    `axis` (0 x, 1 y, 2 z) beyond its ceiling (1.5 × the
                    target on the calibrated joint, the target on another). `force`:
                    the strongest pull was reached. `rounds`: the pulls did
                    not settle.
                  oneOf:
                    - type: 'null'
                    - type: object
                      required: [kind]
                      properties:
                        kind: {type: string, enum: [sweep, force, rounds]}
                        joint: {type: integer, minimum: 0}
                        axis: {type: integer, minimum: 0, maximum: 2}
        calibration:
          $ref: '#/components/schemas/Calibration'
    AxisError:
      type: object
      description: Fit errors on one axis of θ, rad, with degree copies beside them.
      required: [mean_abs_error, max_abs_error, rms_error, range,
                 mean_abs_error_deg, max_abs_error_deg, rms_error_deg, range_deg]
      properties:
        mean_abs_error: {type: number, description: 'Mean of |θ̂ − θ|, rad.'}
        max_abs_error: {type: number, description: 'Max of |θ̂ − θ|, rad.'}
        rms_error: {type: number, description: 'Root mean square of θ̂ − θ, rad.'}
        range: {type: number, description: 'max − min of the truth on this axis, rad.'}
        mean_abs_error_deg: {type: number, description: '`mean_abs_error` in degrees.'}
        max_abs_error_deg: {type: number, description: '`max_abs_error` in degrees.'}
        rms_error_deg: {type: number, description: '`rms_error` in degrees.'}
        range_deg: {type: number, description: '`range` in degrees.'}
        wide_enough:
          type: boolean
          description: |
            The span `range` is wide enough for use: at least 10 × `rms_error`
            and at least 1° (0.01745 rad). Narrower, the fit's error is a
            large part of what it tells apart, and any use that deflects the
            joint further reads out of range. Absent in reports of an older
            handd.
    FittedRange:
      type: object
      description: |
        What a calibration was fitted on. A reading is out of range when some
        sensor's `V − V_rest` lies outside its interval widened on each side
        by 10 % of the interval's span, and by at least 2 mV.
      required: [sensor_v, angles]
      additionalProperties: false
      properties:
        sensor_v:
          type: array
          description: 'Per sensor, `[min, max]` of the voltage relative to the calibration''s rest voltage (`V − V_rest`), V.'
          items:
            type: array
            items: {type: number}
            minItems: 2
            maxItems: 2
        angles:
          type: array
          description: 'Per axis (x twist, y flexion, z abduction), `[min, max]` of the truth θ, rad.'
          minItems: 3
          maxItems: 3
          items:
            type: array
            items: {type: number}
            minItems: 2
            maxItems: 2
    Calibration:
      type: object
      description: |
        A calibration of one joint, `θ = A · φ(V − V_rest)` (θ in rad, V in
        V), as stored and applied by the live pipeline.
      required: [matrix, features, rest]
      properties:
        matrix:
          type: array
          description: A, 3 rows (θx, θy, θz) of one coefficient per feature, rad per feature unit.
          minItems: 3
          maxItems: 3
          items:
            type: array
            items: {type: number}
        features:
          type: array
          minItems: 1
          items: {type: string}
          description: Feature names in column order.
        rest:
          type: array
          items: {type: number}
          description: Rest voltages, V, one per sensor.
        fitted_range:
          $ref: '#/components/schemas/FittedRange'
          description: What it was fitted on; absent when unknown.

    # ---- force ----
    ForceRequest:
      type: object
      additionalProperties: false
      required: [finger, joints, contact]
      properties:
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`.
        joints:
          type: array
          description: One rotation vector per link (rad), in link order.
          items: {$ref: '#/components/schemas/RotationVector'}
        hand_pose:
          $ref: '#/components/schemas/Pose'
          description: '`world_T_hand` (m); identity when omitted.'
        contact:
          $ref: '#/components/schemas/ContactSpec'
        model:
          description: The hand model to use instead of the daemon's; `null` or absent for the daemon's.
          oneOf:
            - $ref: '#/components/schemas/HandModel'
            - type: 'null'
    ContactSpec:
      type: object
      additionalProperties: false
      required: [link, point]
      properties:
        link:
          description: The contacted link, by name (`"distal"`) or by index in the finger's `links`.
          oneOf:
            - type: integer
              minimum: 0
            - type: string
        point:
          $ref: '#/components/schemas/Vec3'
          description: The contact point in that link's frame, m.
    ForceAnswer:
      type: object
      required: [force, force_magnitude, torques, unobservable, residual, angle_residual, contact_world]
      properties:
        force:
          $ref: '#/components/schemas/Vec3'
          description: Force of the object on the finger, world, N.
        force_magnitude:
          type: number
          minimum: 0
          description: '|force|, N.'
        torques:
          type: array
          description: Measured `K θ` per joint, each in its joint's rest frame, N·m.
          items: {$ref: '#/components/schemas/Vec3'}
        unobservable:
          description: Unit axis (world, dimensionless) along which the force is unobservable, or `null`.
          oneOf:
            - $ref: '#/components/schemas/Vec3'
            - type: 'null'
        residual:
          type: number
          minimum: 0
          description: Torque misfit over all joints, N·m.
        angle_residual:
          type: number
          minimum: 0
          description: Angle misfit over all joints, rad.
        contact_world:
          $ref: '#/components/schemas/Vec3'
          description: The contact point in world, m.

    # ---- localize ----
    LocalizeRequest:
      type: object
      additionalProperties: false
      required: [finger, readings]
      properties:
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`.
        readings:
          type: array
          minItems: 2
          maxItems: 5000
          description: >-
            The finger touching one fixed object point, the hand perturbed between readings.
            Up to 16 readings are searched exhaustively (`method` `exhaustive`: every tuple of
            faces, one per reading; at most 200 000 tuples, faces^readings less what the pairwise
            pre-test prunes, are evaluated, beyond that the answer is 400 with the reason).
            From 17 to 5000 readings are a continuous recording of one held contact, in time
            order, localised recursively (`method` `recursive`: one face for all readings,
            cost linear in their number).
          items: {$ref: '#/components/schemas/Reading'}
        faces:
          type: [array, 'null']
          minItems: 1
          description: Faces to consider, as `"<link>:<face>"`; every face of every link when absent.
          items:
            type: string
            pattern: '^.+:[+-][xyz]$'
        min_angle:
          type: [number, 'null']
          exclusiveMinimum: 0
          exclusiveMaximum: 1.5707963267948966
          description: Conditioning test, least angle between planes, rad (default 2° = 0.0349).
        extent_tolerance:
          type: [number, 'null']
          minimum: 0
          description: Extent test tolerance, m (default 0.001).
        angle_tolerance:
          type: [number, 'null']
          minimum: 0
          description: Minimum-energy test, largest angle-space residual of the force fit, rad (default 3.7 × 0.3° = 0.0194).
        max_candidates:
          type: [integer, 'null']
          minimum: 0
          description: How many candidates to list (default 8; the rest are counted in `omitted`).
        method:
          type: [string, 'null']
          enum: [exhaustive, recursive, null]
          description: >-
            `exhaustive` (algorithm 4.1.1 over face tuples, at most 16 readings) or `recursive`
            (the live localiser over the readings in order, one face hypothesis per face, at most
            5000); by default exhaustive up to 16 readings and recursive beyond.
        angle_noise:
          type: [number, 'null']
          exclusiveMinimum: 0
          description: >-
            White noise of every deflection component, rad (default 0.3° = 0.00524): the weights
            of the recursive method and the candidates' `uncertainty_m`.
        model:
          description: The hand model to use instead of the daemon's; `null` or absent for the daemon's.
          oneOf:
            - $ref: '#/components/schemas/HandModel'
            - type: 'null'
    Reading:
      type: object
      additionalProperties: false
      required: [joints]
      properties:
        hand_pose:
          $ref: '#/components/schemas/Pose'
          description: '`world_T_hand` (m); identity when omitted.'
        joints:
          type: array
          description: One rotation vector per link (rad), in link order.
          items: {$ref: '#/components/schemas/RotationVector'}
    Localization:
      type: object
      required: [candidates, best, omitted, pruned, method]
      properties:
        method:
          type: string
          enum: [exhaustive, recursive]
          description: How the readings were localised (see `LocalizeRequest.method`).
        candidates:
          type: array
          description: >-
            Ranked; consistent candidates by `score`, then rejected ones, those that passed more
            tests first. For the recursive method, consistent pads before other faces.
          items: {$ref: '#/components/schemas/Candidate'}
        best:
          type: [integer, 'null']
          minimum: 0
          description: Index in `candidates` of the best consistent candidate, or `null`.
        omitted:
          type: integer
          minimum: 0
          description: Face tuples (recursive, faces) tested in full but not listed (beyond `max_candidates`).
        pruned:
          type: integer
          minimum: 0
          description: Face tuples discarded by the pairwise pre-test (3 or more readings).
    Candidate:
      type: object
      description: One face tuple (one face per reading) and what the tests made of it.
      required: [faces, kind, point, segment, geometric_residual, force, force_residual,
                 consistent, rejected_because, stage, forces, unobservable, force_residuals,
                 point_link, score, uncertainty_m]
      properties:
        faces:
          type: array
          description: '`"<link>:<face>"`, one per reading.'
          items: {type: string}
        kind:
          type: string
          enum: [point, segment]
          description: Whether the planes meet in a point or a line.
        point:
          $ref: '#/components/schemas/Vec3'
          description: |
            World, m. For a segment its most likely point; for a candidate
            rejected by the conditioning test, the reference point projected
            on the mean plane (finite but meaningless).
        segment:
          description: World end points of the clipped segment, m, or `null`.
          oneOf:
            - type: array
              minItems: 2
              maxItems: 2
              items: {$ref: '#/components/schemas/Vec3'}
            - type: 'null'
        geometric_residual:
          type: number
          minimum: 0
          description: RMS distance of `point` from the readings' planes, m.
        force:
          $ref: '#/components/schemas/Vec3'
          description: Force of the object on the finger in the last reading, world, N (zero when the force test was not reached).
        force_residual:
          type: number
          minimum: 0
          description: The worst reading's angle-space residual of the force fit, rad (zero when the force test was not reached).
        consistent:
          type: boolean
          description: Passed every test.
        rejected_because:
          type: array
          description: Why the candidate was rejected, for people (empty when consistent).
          items: {type: string}
        stage:
          type: string
          enum: [conditioning, extent, force]
          description: The last test of algorithm 4.1.1 the candidate went through.
        forces:
          type: array
          description: Per reading (empty when the force test was not reached), force, world, N; no component along `unobservable`.
          items: {$ref: '#/components/schemas/Vec3'}
        unobservable:
          type: array
          description: Per reading, the unit unobservable force axis (world), or `null`.
          items:
            oneOf:
              - $ref: '#/components/schemas/Vec3'
              - type: 'null'
        force_residuals:
          type: array
          description: Per reading, angle-space residual of the force fit, rad.
          items: {type: number}
        point_link:
          type: array
          description: Per reading, `point` in the frame of that reading's face link, m.
          items: {$ref: '#/components/schemas/Vec3'}
        score:
          type: number
          minimum: 0
          description: >-
            `(geometric_residual / extent_tolerance)² + (force_residual / angle_tolerance)²`
            (dimensionless); lower is better. For the recursive method, the squared RMS residual of
            all readings' constraints in units of their noise.
        uncertainty_m:
          type: [number, 'null']
          minimum: 0
          description: >-
            1-σ radius of `point`'s uncertainty (the RMS of its 3-D error) from the readings and
            `angle_noise`, m; `null` for a candidate that is not consistent (exhaustive) or not
            determined (recursive).

    # ---- trace ----
    TraceRequest:
      type: object
      additionalProperties: false
      required: [finger, samples]
      properties:
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`; it needs a `tip`.
        samples:
          type: array
          description: The recording, times non-decreasing.
          items: {$ref: '#/components/schemas/TraceSample'}
        window:
          type: integer
          minimum: 1
          default: 10
          description: Length of the trailing running average, samples (1 = none).
        thresholds:
          $ref: '#/components/schemas/Vec3'
          description: |
            Contact thresholds on |averaged deflection| about x, y, z, rad,
            each > 0 (default 7.5°, 7.2°, 2.6° = [0.1309, 0.1257, 0.0454]).
        joint:
          type: integer
          minimum: 0
          default: 0
          description: The joint whose deflection is thresholded (0 = the base).
        fit:
          type: string
          enum: [none, circle, cylinder]
          default: none
          description: |
            `none`; `circle`: a circle about the given `axis` (a cylinder of
            known direction, at least 3 points); `cylinder`: a free cylinder
            (at least 5 points), `axis` as the starting direction if given.
        axis:
          description: 'Axis direction (world, dimensionless, non-zero); required for `fit: circle`.'
          oneOf:
            - $ref: '#/components/schemas/Vec3'
            - type: 'null'
        hand_timing:
          type: string
          enum: [sample, window_centre]
          default: sample
          description: |
            What a traced point is computed from: `sample`, the tip of its
            own sample (its deflections and hand pose; the running average
            only decides contact), exact for exact input; `window_centre`,
            the averaged deflections with the hand pose at the centre of the
            averaging window (less sensor noise, a residual lag where the
            deflection does not change linearly).
        model:
          description: The hand model to use instead of the daemon's; `null` or absent for the daemon's.
          oneOf:
            - $ref: '#/components/schemas/HandModel'
            - type: 'null'
    TraceSample:
      type: object
      additionalProperties: false
      required: [t, joints]
      properties:
        t:
          type: number
          description: Time, s.
        hand_pose:
          $ref: '#/components/schemas/Pose'
          description: '`world_T_hand` (m); identity when omitted.'
        joints:
          type: array
          description: One rotation vector per link (rad), in link order.
          items: {$ref: '#/components/schemas/RotationVector'}
    TraceAnswer:
      type: object
      required: [contact, points, point_samples, fit]
      properties:
        contact:
          type: array
          description: One contact flag per input sample.
          items: {type: boolean}
        points:
          type: array
          description: The tip in world, m, for every sample in contact, in sample order.
          items: {$ref: '#/components/schemas/Vec3'}
        point_samples:
          type: array
          description: Index of the input sample of each point.
          items: {type: integer, minimum: 0}
        fit:
          description: 'The shape fit, or `null` for `fit: none`.'
          oneOf:
            - $ref: '#/components/schemas/ShapeFit'
            - type: 'null'
    ShapeFit:
      type: object
      description: A fitted circle or cylinder, world frame.
      required: [center, axis, radius, rms_residual, diameter, max_abs_residual,
                 radius_mm, diameter_mm, rms_residual_mm, n_points]
      properties:
        center:
          $ref: '#/components/schemas/Vec3'
          description: The point of the axis in the plane through the points' centroid perpendicular to the axis, m.
        axis:
          $ref: '#/components/schemas/Vec3'
          description: Unit axis direction (dimensionless).
        radius:
          type: number
          description: m.
        rms_residual:
          type: number
          minimum: 0
          description: RMS of (distance to axis − radius), m.
        diameter:
          type: number
          description: m.
        max_abs_residual:
          type: number
          minimum: 0
          description: Largest |distance to axis − radius|, m.
        radius_mm: {type: number, description: '`radius` in mm.'}
        diameter_mm: {type: number, description: '`diameter` in mm.'}
        rms_residual_mm: {type: number, description: '`rms_residual` in mm.'}
        n_points:
          type: integer
          minimum: 0
          description: Points fitted.

    # ---- meta ----
    Health:
      type: object
      required: [status, version, uptime_s, source]
      properties:
        status:
          type: string
          const: ok
        version:
          type: string
          description: The daemon's version, e.g. `0.1.0`.
        uptime_s:
          type: number
          minimum: 0
          description: Time since start-up, s.
        source:
          $ref: '#/components/schemas/Source'
    Source:
      type: string
      enum: [sim, can, replay]
      description: |
        Where the bus comes from: `sim` the simulated hand on the in-process
        bus, `can` a SocketCAN interface (real hardware or `handd-sim` on a
        vcan), `replay` a recorded candump log (read-only).

    # ---- hand ----
    Hand:
      type: object
      description: The host's view of the hand.
      required: [state, fault, enabled, source, bus, fingers, actuator, hand_pose,
                 hand_pose_age_s, sample_rate_hz]
      properties:
        state:
          type: string
          enum: [disabled, enabled, estopped, fault, unknown]
          description: |
            The hand's actuator state as it reports it (`unknown` before its
            first status frame); `fault` at once when the hand reports that
            its actuator stopped on a fault (the FAULT frame), until `recover`.
        fault:
          type: [string, 'null']
          description: The hand's fault, or `null`.
        enabled:
          type: boolean
          description: |
            Whether the host requests the motor enabled; `false` as soon as
            the actuator stops on a fault (then recover, and enable again).
        source:
          $ref: '#/components/schemas/Source'
        bus:
          $ref: '#/components/schemas/BusHealth'
        fingers:
          type: array
          description: One entry per finger of the model, in order.
          items: {$ref: '#/components/schemas/FingerStatus'}
        actuator:
          description: The tendon actuator's newest status, or `null` before the first one.
          oneOf:
            - $ref: '#/components/schemas/ActuatorStatus'
            - type: 'null'
        hand_pose:
          $ref: '#/components/schemas/Pose'
          description: '`world_T_hand` in use (m): from the simulated arm, or the newest `PUT /v1/hand/pose`.'
        hand_pose_age_s:
          type: [number, 'null']
          minimum: 0
          description: Age of `hand_pose`, s; `null` when no pose was ever received.
        sample_rate_hz:
          type: number
          minimum: 0
          description: Measured sensor sample rate, Hz (1000 nominal).
    BusHealth:
      type: object
      description: Bus-level counters since start-up.
      required: [frames, error_frames, undecodable, unknown_id, sync_gaps, silent,
                 silent_events, recoveries, bus_off_events, error, ended]
      properties:
        frames: {type: integer, minimum: 0, description: Frames received.}
        error_frames: {type: integer, minimum: 0, description: CAN error frames seen.}
        undecodable: {type: integer, minimum: 0, description: Frames with a known id that did not decode.}
        unknown_id: {type: integer, minimum: 0, description: Frames with an id outside the protocol.}
        sync_gaps: {type: integer, minimum: 0, description: SYNC counter jumps (whole samples lost on the bus).}
        silent: {type: boolean, description: No frame for 50 ms (bus-off or unplugged).}
        silent_events: {type: integer, minimum: 0, description: Times the bus went silent.}
        recoveries: {type: integer, minimum: 0, description: Times the bus came back.}
        bus_off_events: {type: integer, minimum: 0, description: Times the controller went bus-off.}
        error:
          type: [string, 'null']
          description: The bus backend's last error (e.g. the interface went down), or `null`.
        ended:
          type: boolean
          description: The bus ended (a replayed log ran out).
    FingerStatus:
      type: object
      required: [index, name, link_health, frames, gaps, stale, stale_events, calibrations, contact, stuck_sensors]
      properties:
        index: {type: integer, minimum: 0, description: Index in the model's `fingers`.}
        name: {type: string}
        link_health:
          type: number
          minimum: 0
          maximum: 1
          description: Fraction of the last second's SYNCs that brought this finger's frame.
        frames: {type: integer, minimum: 0, description: Sensor frames received.}
        gaps: {type: integer, minimum: 0, description: Samples missed (no frame for a SYNC).}
        stale: {type: boolean, description: No frame for 20 ms.}
        stale_events: {type: integer, minimum: 0, description: Times the finger went stale.}
        calibrations:
          type: array
          description: The active calibration's id per joint, `null` for an uncalibrated joint.
          items:
            type: [integer, 'null']
            minimum: 1
        contact: {type: boolean, description: Whether the newest estimate is in contact.}
        stuck_sensors:
          type: array
          items: {type: integer, minimum: 0, maximum: 3}
          uniqueItems: true
          description: The newest estimate's stuck sensors (`quality.stuck_sensors`).
    ActuatorStatus:
      type: object
      required: [position, current, temperature, state, faults]
      properties:
        position: {type: number, description: 'Tendon travel, m (0 = slack).'}
        current: {type: number, description: 'Motor current, A.'}
        temperature: {type: number, description: 'Motor temperature, °C.'}
        state:
          type: string
          enum: [disabled, enabled, estopped, fault]
          description: The actuator's state as it reports it.
        faults:
          type: array
          description: Active fault bits by name.
          items:
            type: string
            enum: [overcurrent, overtemperature, position_limit, host_heartbeat_lost, estop]
    PoseBody:
      type: object
      additionalProperties: false
      description: '`world_T_hand`: the hand''s pose in world, m; the quaternion must be unit within 1e-3.'
      required: [position, orientation]
      properties:
        position:
          $ref: '#/components/schemas/Vec3'
          description: m.
        orientation:
          $ref: '#/components/schemas/Quat'
        t:
          type: [number, 'null']
          description: |
            When the arm was at this pose: Unix time, s, on the daemon's clock
            (within 60 s of it, else 400). Omitted or `null`: the time the
            request arrives.
    HandPose:
      type: object
      required: [hand_pose]
      properties:
        hand_pose:
          $ref: '#/components/schemas/Pose'

    # ---- calibrations ----
    CalibrationList:
      type: object
      required: [calibrations]
      properties:
        calibrations:
          type: array
          items: {$ref: '#/components/schemas/CalibrationRecord'}
    CalibrationRecord:
      type: object
      description: A stored calibration of one joint, `θ = A · φ(V − V_rest)`, and the report of its fit.
      required: [id, finger, joint, created_at, source, job_id, active, features, matrix, rest, report,
                 fitted_range, warnings]
      properties:
        id: {type: integer, minimum: 1}
        finger: {type: integer, minimum: 0, description: Index of the finger in the model's `fingers`.}
        joint: {type: integer, minimum: 0, description: Index of the joint (= link) in the finger.}
        created_at: {type: number, description: 'Unix time, s.'}
        source:
          type: string
          enum: [job, upload]
          description: Fitted by a calibration job or from an uploaded recording.
        job_id:
          type: [integer, 'null']
          minimum: 1
          description: The calibration job that made it, or `null` for an upload.
        active:
          type: boolean
          description: Whether the live pipeline applies it to its joint.
        features:
          type: array
          items: {type: string}
          description: Feature names in column order.
        matrix:
          type: array
          description: A, 3 rows (θx, θy, θz) of one coefficient per feature, rad per feature unit.
          minItems: 3
          maxItems: 3
          items:
            type: array
            items: {type: number}
        rest:
          type: array
          items: {type: number}
          description: Rest voltages, V, one per sensor.
        report:
          $ref: '#/components/schemas/CalibrationAnswer'
        fitted_range:
          description: |
            The sensor voltages (relative to `rest`) and angles the fit saw;
            `null` for a calibration stored by an older handd, whose range is
            unknown: estimates never flag its joint `out_of_range` (the
            record's `warnings` say so).
          oneOf:
            - $ref: '#/components/schemas/FittedRange'
            - type: 'null'
        warnings:
          type: array
          items: {type: string}
          description: What a user should know about this calibration (an unknown fitted range), in words.
    CalibrationUpload:
      type: object
      additionalProperties: false
      description: |
        A `POST /v1/compute/calibration` request and the joint it
        calibrates. Sample and truth times must be finite and strictly
        increasing; every sample has as many voltages as the joint has
        sensors.
      required: [finger, joint, samples, truth]
      properties:
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`.
        joint:
          type: integer
          minimum: 0
          description: Index of the joint (= link) in the finger.
        samples:
          type: array
          minItems: 1
          items: {$ref: '#/components/schemas/VoltageSample'}
        truth:
          type: array
          minItems: 2
          items: {$ref: '#/components/schemas/TruthSample'}
        rest:
          type: [array, 'null']
          items: {type: number}
          description: Rest voltages, V, one per sensor; when absent, the mean over the first `rest_window_s` of the samples.
        features:
          $ref: '#/components/schemas/FeatureSpec'
        sync:
          type: string
          enum: [none, auto]
          default: none
          description: |
            `none`: offset 0 s. `auto`: find the clock offset between the two
            streams from the sharp deflection at the start of the recording
            (the paper's string pull) by cross-correlation, polished to the
            offset of least fit residual; when the correlation is weak (the
            motion started at once, with no rest before the pull), the offset
            of least fit residual over ±`max_offset_s` (see `sync_method`).
        rest_window_s:
          type: number
          exclusiveMinimum: 0
          default: 0.2
          description: Length of the rest window at the start of the samples, s.
        sync_window_s:
          type: number
          exclusiveMinimum: 0
          default: 3.0
          description: Span at the start of the recording searched for the sync pulse, s.
        max_offset_s:
          type: number
          exclusiveMinimum: 0
          default: 1.0
          description: 'Bound on |clock offset| searched by `sync: auto`, s.'
        sync_step_s:
          type: number
          exclusiveMinimum: 0
          default: 0.001
          description: Grid step of the sync cross-correlation, s; at most half of `max_offset_s` and of `sync_window_s`.
        model:
          description: Accepted for uniformity with the other requests and ignored (any value).

    # ---- jobs ----
    JobKind:
      type: string
      enum: [calibration, tare, trace, localize, grasp]
    JobStatus:
      type: string
      enum: [queued, running, succeeded, failed, cancelled]
    LeaseSeconds:
      type: number
      minimum: 1
      maximum: 3600
      default: 30
      description: |
        Motion jobs only: the job is cancelled (message `lease expired`)
        when neither `GET /v1/jobs/{id}` nor `POST /v1/jobs/{id}/renew`
        arrives for this long, s.
    JobRequest:
      description: A job to start, by `kind`. Unknown keys are refused.
      oneOf:
        - $ref: '#/components/schemas/CalibrationJobRequest'
        - $ref: '#/components/schemas/TareJobRequest'
        - $ref: '#/components/schemas/TraceJobRequest'
        - $ref: '#/components/schemas/LocalizeJobRequest'
        - $ref: '#/components/schemas/GraspJobRequest'
      discriminator:
        propertyName: kind
        mapping:
          calibration: '#/components/schemas/CalibrationJobRequest'
          tare: '#/components/schemas/TareJobRequest'
          trace: '#/components/schemas/TraceJobRequest'
          localize: '#/components/schemas/LocalizeJobRequest'
          grasp: '#/components/schemas/GraspJobRequest'
    CalibrationJobRequest:
      type: object
      additionalProperties: false
      description: |
        Calibrates one joint's sensors (paper §2, eq. 1–2) and stores the
        fit as a calibration record (`source: job`). In simulation the
        simulated arm excites the finger (a sharp string pull for the clock
        sync, then random tip forces) for `duration_s` while the simulated
        tracker measures the joint's true deflection; a motion job. With
        real hardware the job records the sensors for `duration_s` while
        the operator moves the finger, then waits for the tracker's data on
        `POST /v1/jobs/{id}/truth`. Result: `CalibrationJobResult`.
      required: [kind, finger, joint]
      properties:
        kind: {type: string, const: calibration}
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`.
        joint:
          type: integer
          minimum: 0
          description: Index of the joint (= link) in the finger.
        duration_s:
          type: number
          minimum: 3
          maximum: 120
          default: 10
          description: Length of the recording, s (the sync pull comes at 0.5 s).
        features:
          $ref: '#/components/schemas/FeatureSpec'
        activate:
          type: boolean
          default: false
          description: Activate the new calibration when the job succeeds.
        lease_s:
          $ref: '#/components/schemas/LeaseSeconds'
      examples:
        - {kind: calibration, finger: 0, joint: 0, duration_s: 10, features: paper, activate: false, lease_s: 30}
    TareJobRequest:
      type: object
      additionalProperties: false
      description: |
        With the fingers in free air and still, the mean hall voltages of
        every joint of one finger (or of every finger) over `duration_s`
        become its rest voltages (`V_rest` of eq. 1), replacing the
        calibration's own, so that sensor drift does not read as
        deflection. Fails (`not_at_rest`) when a joint's voltages vary by
        more than 10 mV (standard deviation). Not a motion job. Result:
        `TareJobResult`.
      required: [kind]
      properties:
        kind: {type: string, const: tare}
        finger:
          type: [integer, 'null']
          minimum: 0
          description: Index of the finger in the model's `fingers`; every finger when omitted or `null`.
        duration_s:
          type: number
          minimum: 0.1
          maximum: 60
          default: 1
          description: Averaging time, s.
      examples:
        - {kind: tare, finger: 0, duration_s: 1}
    TraceJobRequest:
      type: object
      additionalProperties: false
      description: |
        Traces an object's surface (paper §3). The simulated arm takes the
        hand around the target (150 mm outside the guessed surface) to its
        far side, probes radially until the finger feels the surface, then
        sweeps the fingertip in `passes` arcs about the guessed axis (at
        heights spread ±40 mm along it, ±`sweep` about it) with the
        undeflected tip `depth` inside the probed surface, so the compliant
        finger bends and stays in contact however far off the guessed radius
        is (within 50 mm outside to 40 mm inside). The contact
        detector picks the samples in contact, the tip through the chain of
        calibrated deflections gives the surface points (world, m), and a
        circle about the guessed axis (and a free cylinder) is fitted to
        them. A motion job; it needs the simulated arm (409 `needs_arm`
        with real hardware: record the pass and use `POST /v1/compute/trace`).
        Result: `TraceJobResult`.
      required: [kind, finger, target]
      properties:
        kind: {type: string, const: trace}
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`; it needs a `tip`.
        target:
          $ref: '#/components/schemas/CylinderTarget'
        passes:
          type: integer
          minimum: 1
          maximum: 10
          default: 3
          description: Number of arcs across the object.
        depth:
          type: number
          exclusiveMinimum: 0
          exclusiveMaximum: 0.05
          default: 0.0125
          description: How far the undeflected tip runs inside the probed surface, m; below the radius.
        speed:
          type: number
          minimum: 0.001
          maximum: 0.2
          default: 0.04
          description: Tip speed along the arcs, m/s.
        sweep:
          type: number
          minimum: 0.05
          maximum: 1.5
          default: 0.6
          description: Half the angle swept about the axis, rad.
        thresholds:
          type: array
          items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
          minItems: 3
          maxItems: 3
          default: [0.05236, 0.05236, 0.05236]
          description: Contact thresholds on the 10-sample average of the base joint's deflection about x, y, z, rad (3° each by default).
        lease_s:
          $ref: '#/components/schemas/LeaseSeconds'
      examples:
        - {kind: trace, finger: 0, target: {kind: cylinder, center: [0.3, 0.0, 0.1], axis: [0.0, 0.0, 1.0], radius: 0.0635}, passes: 3, depth: 0.015, speed: 0.04, lease_s: 30}
    CylinderTarget:
      type: object
      additionalProperties: false
      description: A guess of the object to trace, world frame.
      required: [kind, center, axis, radius]
      properties:
        kind:
          type: string
          enum: [cylinder]
        center:
          $ref: '#/components/schemas/Vec3'
          description: A point on the cylinder's axis, m.
        axis:
          $ref: '#/components/schemas/Vec3'
          description: Axis direction (dimensionless, non-zero).
        radius:
          type: number
          minimum: 0.002
          maximum: 1
          description: Guessed radius, m.
    LocalizeJobRequest:
      type: object
      additionalProperties: false
      description: |
        Localises a contact on the finger (paper §4). The simulated arm
        keeps the hand's orientation and puts the centre of the last link's
        pad 20 mm before `approach.point`, moves along `approach.direction`
        at 5 mm/s (at most 60 mm) until the base joint's averaged
        deflection shows contact, presses 3 mm further, then tilts the hand
        by ±`tilt`, ±2·`tilt`, … about its y axis, one reading (hand pose
        and mean joint deflections) per hold, and runs algorithm 4.1.1 on
        the readings. Afterwards the live estimate uses the found point
        while the contact lasts. When no candidate is consistent the job
        fails with `no_consistent_contact`: the error message lists the
        candidates' reasons (and the joints that read outside their
        calibration's range), and `result` keeps them all. A motion job; it needs the simulated arm
        (409 `needs_arm` with real hardware: record the readings and use
        `POST /v1/compute/localize`). Result: `LocalizeJobResult`.
      required: [kind, finger, approach]
      properties:
        kind: {type: string, const: localize}
        finger:
          type: integer
          minimum: 0
          description: Index of the finger in the model's `fingers`.
        approach:
          $ref: '#/components/schemas/Approach'
        perturbations:
          type: integer
          minimum: 2
          maximum: 8
          default: 2
          description: Readings taken in contact, each after a tilt of the hand.
        tilt:
          type: number
          minimum: 0.01
          maximum: 0.3
          default: 0.0698
          description: Tilt step of the perturbations, rad (default 4°).
        faces:
          type: array
          minItems: 1
          description: Faces to consider, as `"<link>:<face>"`; the pads when absent.
          items:
            type: string
            pattern: '^.+:[+-][xyz]$'
        lease_s:
          $ref: '#/components/schemas/LeaseSeconds'
      examples:
        - {kind: localize, finger: 0, approach: {point: [0.3, -0.0635, 0.1], direction: [0.0, 1.0, 0.0]}, perturbations: 2, lease_s: 30}
    Approach:
      type: object
      additionalProperties: false
      description: The straight line along which the hand brings the finger to the object, world frame.
      required: [point, direction]
      properties:
        point:
          $ref: '#/components/schemas/Vec3'
          description: The point to touch, m (finite).
        direction:
          $ref: '#/components/schemas/Vec3'
          description: Direction of motion (dimensionless, non-zero).
    GraspJobRequest:
      type: object
      additionalProperties: false
      description: |
        Closes the hand by winding the tendon in (position mode) at `speed`
        until a finger reports contact, the motor current reaches
        `current_max` (the force limit: tension is proportional to current)
        or the tendon reaches `position_max`; then holds for `hold_s` and
        releases. Values above the model's actuator limits are refused, and
        every setpoint is clamped to them before it leaves. A motion job.
        Tendon tension also flexes the joints, so in free air the job ends on
        "contact" once the tendon alone bends a finger past the live
        detection thresholds. Result: `GraspJobResult`.
      required: [kind]
      properties:
        kind: {type: string, const: grasp}
        speed:
          type: number
          minimum: 0.0001
          maximum: 0.05
          default: 0.005
          description: Tendon speed, m/s.
        current_max:
          type: number
          exclusiveMinimum: 0
          description: Force limit as motor current, A; at most the model's `actuator.current_max` (the default).
        position_max:
          type: number
          exclusiveMinimum: 0
          description: Tendon travel limit, m; within the model's tendon range (default its `actuator.position_max`).
        hold_s:
          type: number
          minimum: 0
          maximum: 600
          default: 1.0
          description: How long to hold after closing, s.
        lease_s:
          $ref: '#/components/schemas/LeaseSeconds'
      examples:
        - {kind: grasp, speed: 0.005, current_max: 1.0, hold_s: 2.0, lease_s: 30}
    JobAccepted:
      type: object
      required: [id, status]
      properties:
        id: {type: integer, minimum: 1}
        status:
          type: string
          const: queued
    RecordingRequest:
      type: object
      additionalProperties: false
      required: [kind]
      properties:
        kind:
          $ref: '#/components/schemas/RecordingKind'
        duration_s:
          type: [number, 'null']
          exclusiveMinimum: 0
          maximum: 86400
          description: Stop after this many seconds; omitted or `null`, record until stopped.
    RecordingKind:
      type: string
      enum: [candump, mcap]
      description: '`candump`: the bus as a `candump -l` log; `mcap`: a session as MCAP: the estimates, joints and job events, and everything the estimates are computed from (replayable exactly with `handd replay`).'
    RecordingList:
      type: object
      required: [recordings, running, max_running]
      properties:
        recordings:
          type: array
          description: Newest first.
          items: {$ref: '#/components/schemas/Recording'}
        running: {type: integer, minimum: 0, description: Recordings running now.}
        max_running: {type: integer, minimum: 1, description: Recordings that may run at once.}
    Recording:
      type: object
      required: [id, kind, file, status, started_at, stopped_at, duration_s, messages,
                 bytes, lost, stop_reason, error]
      properties:
        id: {type: integer, minimum: 1}
        kind:
          $ref: '#/components/schemas/RecordingKind'
        file: {type: string, description: 'The file''s name in `<data_dir>/recordings/`.'}
        status:
          type: string
          enum: [recording, finished, failed]
        started_at: {type: number, description: "Unix time, s."}
        stopped_at: {type: [number, 'null'], description: 'Unix time, s; `null` while recording.'}
        duration_s: {type: [number, 'null'], description: 'The requested length, s; `null`: until stopped.'}
        messages: {type: integer, minimum: 0, description: Frames (candump) or messages (MCAP) written so far.}
        bytes: {type: integer, minimum: 0, description: The file's size.}
        lost: {type: integer, minimum: 0, description: Frames or messages the recorder could not keep up with.}
        stop_reason:
          type: [string, 'null']
          enum: [request, duration, shutdown, size_limit, error, source_closed, interrupted, null]
          description: |
            Why it stopped: `request` (stopped by a client), `duration`
            (`duration_s` elapsed), `shutdown` (the daemon stopped),
            `size_limit` (the file reached 4 GiB), `error` (a write failed),
            `source_closed`, `interrupted` (the daemon died while recording;
            marked at the next start).
        error: {type: [string, 'null'], description: Why a failed recording failed.}
    JobList:
      type: object
      required: [jobs]
      properties:
        jobs:
          type: array
          description: Newest first.
          items: {$ref: '#/components/schemas/Job'}
    Job:
      type: object
      required: [id, kind, status, params, progress, message, result, error,
                 created_at, started_at, finished_at]
      properties:
        id: {type: integer, minimum: 1}
        kind:
          $ref: '#/components/schemas/JobKind'
        status:
          $ref: '#/components/schemas/JobStatus'
        params:
          type: object
          description: The request's parameters (defaults filled in).
        progress:
          type: number
          minimum: 0
          maximum: 1
          description: Fraction done.
        message:
          type: [string, 'null']
          description: What the job is doing, or why it stopped (e.g. `lease expired`), for people.
        result:
          type: [object, 'null']
          description: |
            When `succeeded`, the result of its kind (`CalibrationJobResult`,
            `TareJobResult`, `TraceJobResult`, `LocalizeJobResult`,
            `GraspJobResult`); when `failed`, what the job found before it
            failed, where that helps (a localize job failed with
            `no_consistent_contact` keeps its `LocalizeJobResult`, every
            candidate with its `rejected_because`); else `null`.
        error:
          description: When `failed`, the error, else `null`.
          oneOf:
            - type: object
              required: [code, message]
              properties:
                code: {type: string}
                message: {type: string}
            - type: 'null'
        created_at: {type: number, description: 'Unix time, s.'}
        started_at: {type: [number, 'null'], description: 'Unix time, s; `null` while queued.'}
        finished_at: {type: [number, 'null'], description: 'Unix time, s; `null` until the job ends.'}
    TruthUpload:
      type: object
      additionalProperties: false
      required: [truth]
      properties:
        truth:
          type: array
          minItems: 10
          description: Tracker readings of the joint's deflection (at least 10), times strictly increasing (tracker clock).
          items: {$ref: '#/components/schemas/TruthSample'}
    CalibrationJobResult:
      type: object
      description: '`result` of a calibration job.'
      required: [calibration_id, activated, report]
      properties:
        calibration_id: {type: integer, minimum: 1, description: The stored calibration record.}
        activated: {type: boolean}
        report:
          $ref: '#/components/schemas/CalibrationAnswer'
    TareJobResult:
      type: object
      description: '`result` of a tare job.'
      required: [rest, rest_pose]
      properties:
        rest:
          type: array
          description: The new rest voltages, one entry per joint.
          items:
            type: object
            required: [finger, joint, volts, volts_std]
            properties:
              finger: {type: integer, minimum: 0}
              joint: {type: integer, minimum: 0}
              volts:
                type: array
                items: {type: number}
                description: Mean rest voltage per sensor, V.
              volts_std:
                type: array
                items: {type: number}
                description: Standard deviation per sensor, V.
              drift:
                $ref: '#/components/schemas/Vec3'
                description: The mean deflection the old rest voltages read, rad.
        rest_pose:
          type: array
          description: Per tared finger, its tip at rest in the hand frame, m (`null` without a tip).
          items:
            type: object
            required: [finger, tip_hand]
            properties:
              finger: {type: integer, minimum: 0}
              tip_hand:
                oneOf:
                  - $ref: '#/components/schemas/Vec3'
                  - type: 'null'
    TraceJobResult:
      type: object
      description: '`result` of a trace job.'
      required: [points, fit, cylinder_fit, diameter, diameter_mm, n_samples, n_contacts, probed_radius]
      properties:
        points:
          type: array
          description: Traced surface points, world, m.
          items: {$ref: '#/components/schemas/Vec3'}
        fit:
          $ref: '#/components/schemas/ShapeFit'
          description: The circle fitted about the guessed axis.
        cylinder_fit:
          description: A free cylinder fitted to the points (the guessed axis as start), or `null` when it fails.
          oneOf:
            - $ref: '#/components/schemas/ShapeFit'
            - type: 'null'
        diameter: {type: number, description: "Fitted diameter, m."}
        diameter_mm: {type: number, description: '`diameter` in mm.'}
        n_samples: {type: integer, minimum: 0, description: Samples recorded.}
        n_contacts: {type: integer, minimum: 0, description: Samples in contact.}
        probed_radius: {type: number, description: 'Distance of the surface from the guessed axis where the probe felt it, m.'}
    LocalizeJobResult:
      description: '`result` of a localize job: the compute/localize answer (points in world, m) and the readings it used.'
      allOf:
        - $ref: '#/components/schemas/Localization'
        - type: object
          required: [readings, held]
          properties:
            readings:
              type: array
              description: |
                The readings taken (hand pose, mean joint deflections) and, per
                joint, whether it read outside its calibration's fitted range
                during the reading (its deflection is then an extrapolation).
              items:
                type: object
                required: [hand_pose, joints, out_of_range]
                properties:
                  hand_pose: {$ref: '#/components/schemas/Pose'}
                  joints:
                    type: array
                    items: {$ref: '#/components/schemas/RotationVector'}
                  out_of_range:
                    type: array
                    items: {type: boolean}
            held:
              description: The best point, now held for the live estimate, in its link's frame (m), or `null`.
              oneOf:
                - type: object
                  required: [link, point_link]
                  properties:
                    link: {type: string}
                    point_link: {$ref: '#/components/schemas/Vec3'}
                - type: 'null'
    GraspJobResult:
      type: object
      description: '`result` of a grasp job.'
      required: [reason, contacts, position, actuator]
      properties:
        reason:
          type: string
          enum: [contact, current_limit, position_limit]
          description: Why the closing stopped.
        contacts:
          type: array
          description: Indices of the fingers in contact at the end of the closing.
          items: {type: integer, minimum: 0}
        position: {type: number, description: "Tendon travel commanded at the end of the closing, m."}
        actuator:
          type: [object, 'null']
          description: 'The actuator''s last status: `position` (m), `current` (A), `temperature` (°C).'
          properties:
            position: {type: number}
            current: {type: number}
            temperature: {type: number}

    # ---- estimates ----
    StreamEvent:
      type: object
      description: |
        One Server-Sent Event of `/v1/estimates/stream`, as an SSE parser
        reads it: `event` names the message's topic (or `dropped`), `id` is
        its `seq`, and `data` is the message itself as JSON text.
      required: [event, data]
      properties:
        event:
          type: string
          enum: [estimate, joints, raw, status, job, sim_truth, dropped]
        id:
          type: string
          pattern: '^[0-9]+$'
          description: The message's `seq` (absent on `dropped`, which keeps the previous id).
        retry: {type: integer}
        data:
          type: string
          contentMediaType: application/json
          contentSchema: {$ref: '#/components/schemas/StreamMessage'}
    StreamMessage:
      description: |
        A message of the streams (`api/asyncapi.yaml` describes them in
        full): a data message of a topic, or a `dropped` notice.
      oneOf:
        - $ref: '#/components/schemas/StreamDataMessage'
        - $ref: '#/components/schemas/DroppedNotice'
    StreamDataMessage:
      type: object
      description: |
        `{"topic","finger","seq","t","data"}`: `finger` for the per-sample
        topics, `seq` counting per topic and finger, `t` the sample's time
        (Unix s), `data` the topic's payload.
      required: [topic, seq, t, data]
      properties:
        topic:
          type: string
          enum: [estimate, joints, raw, status, job, sim_truth]
        finger: {type: integer, minimum: 0}
        seq: {type: integer, minimum: 0}
        t: {type: number}
        data: {type: object}
      allOf:
        - if: {properties: {topic: {const: estimate}}}
          then: {properties: {data: {$ref: '#/components/schemas/Estimate'}}}
        - if: {properties: {topic: {const: status}}}
          then: {properties: {data: {$ref: '#/components/schemas/Hand'}}}
        - if: {properties: {topic: {const: job}}}
          then: {properties: {data: {$ref: '#/components/schemas/Job'}}}
        - if: {properties: {topic: {const: joints}}}
          then:
            properties:
              data:
                type: object
                required: [finger, sync, joints]
                properties:
                  finger: {type: integer, minimum: 0}
                  sync: {type: integer, minimum: 0, maximum: 65535}
                  joints:
                    type: array
                    items: {$ref: '#/components/schemas/RotationVector'}
        - if: {properties: {topic: {const: raw}}}
          then:
            properties:
              data:
                type: object
                required: [finger, sync, counts, volts]
                properties:
                  finger: {type: integer, minimum: 0}
                  sync: {type: integer, minimum: 0, maximum: 65535}
                  counts:
                    type: array
                    items: {type: integer, minimum: 0, maximum: 65535}
                    minItems: 4
                    maxItems: 4
                  volts:
                    type: array
                    items: {type: number}
    DroppedNotice:
      type: object
      description: Messages of a topic (and finger) this client fell behind on and did not get.
      required: [op, topic, count]
      properties:
        op: {type: string, const: dropped}
        topic: {type: string}
        finger: {type: integer, minimum: 0}
        count: {type: integer, minimum: 1}
    LatestEstimates:
      type: object
      required: [estimates]
      properties:
        estimates:
          type: array
          description: One per finger of the model, `null` for a finger without an estimate yet.
          items:
            oneOf:
              - $ref: '#/components/schemas/Estimate'
              - type: 'null'
    Estimate:
      type: object
      description: One estimate of one finger, as the live pipeline streams it.
      required: [t, seq, finger, sync, joints, volts, contact, contact_point, force,
                 force_magnitude, unobservable, quality, age_s]
      properties:
        t: {type: number, description: 'Sample time on the hand''s clock, anchored to the host clock, s.'}
        seq: {type: integer, minimum: 0, description: Estimates of this finger since start; consecutive unless a sample was lost on the bus.}
        finger: {type: integer, minimum: 0}
        sync: {type: integer, minimum: 0, maximum: 65535, description: 'The SYNC counter of the sample (16 bit, wraps).'}
        joints:
          type: array
          description: One rotation vector per joint (rad), in link order.
          items: {$ref: '#/components/schemas/RotationVector'}
        volts:
          type: array
          description: Sensor voltages, V.
          items: {type: number}
        contact:
          type: string
          enum: [none, contact]
        contact_point:
          description: Where the contact is, or `null` without contact.
          oneOf:
            - $ref: '#/components/schemas/ContactPoint'
            - type: 'null'
        force:
          type: [array, 'null']
          description: Force of the object on the finger, world, N; `null` without contact.
          items: {type: number}
          minItems: 3
          maxItems: 3
        force_magnitude:
          type: [number, 'null']
          minimum: 0
          description: '|force|, N.'
        unobservable:
          type: [array, 'null']
          description: Unit axis (world) along which the force is unobservable, or `null`.
          items: {type: number}
          minItems: 3
          maxItems: 3
        quality:
          $ref: '#/components/schemas/EstimateQuality'
        age_s:
          type: number
          minimum: 0
          description: |
            How old the estimate's data are, s: from the sample's time to its
            arrival on the host. While the finger's node is silent
            (`quality.stale`) its estimates go on at the sensor rate, each
            with the last sample's values and `t` and the next `seq`, and
            `age_s` from that `t` to when it was made; `/v1/estimates/latest`
            gives the newest aged to the request.
    ContactPoint:
      type: object
      required: [link, face, source, point_link, point_world, uncertainty_m, readings]
      properties:
        link: {type: string, description: The contacted link's name.}
        face:
          type: [string, 'null']
          pattern: '^[+-][xyz]$'
          description: The contacted face (`+x` … `-z`), or `null` when unknown.
        source:
          type: string
          enum: [tip, live, job]
          description: '`tip`: the last link''s tip assumed (nothing localised); `live`: localised from the hand''s motion during this contact; `job`: found by a localize job.'
        point_link:
          $ref: '#/components/schemas/Vec3'
          description: The point in the link's frame, m.
        point_world:
          $ref: '#/components/schemas/Vec3'
          description: The point in world, m.
        uncertainty_m:
          type: [number, 'null']
          minimum: 0
          description: 1-σ radius of the point's uncertainty (the RMS of its 3-D error), m; `null` for the tip.
        readings:
          type: integer
          minimum: 0
          description: Readings (samples) of this contact the live localiser has taken; a live point rests on them.
    EstimateQuality:
      type: object
      required: [calibration_missing, stale, single_contact_consistent, out_of_range, pose_age_s, pose_extrapolated, stuck_sensors]
      properties:
        calibration_missing: {type: boolean, description: A joint of the finger has no active calibration (its deflection reads zero).}
        stale: {type: boolean, description: 'The finger''s sensor node has gone silent (no frame for 20 ms): the estimate repeats the last sample''s values, `age_s` says how old they are.'}
        single_contact_consistent:
          type: [boolean, 'null']
          description: 'Whether one contact force explains the deflections (the force-consistency test): `true` for a live point and for a tip or job point that passes it on this sample, `false` when no face hypothesis or point does; `null` without contact.'
        out_of_range:
          type: array
          items: {type: boolean}
          description: |
            One per joint: the sample's sensor voltages lie outside what the
            joint's calibration was fitted on (with a margin of 10 % of the
            fitted span, at least 2 mV). Such a joint is not used for the
            force: where the force needs it, `force` is `null`. `false` for a
            joint without a calibration or whose fitted range is unknown.
        pose_age_s:
          type: [number, 'null']
          minimum: 0
          description: |
            How far in time the hand pose used is from a known one, s: 0 when
            the sample's time lies between two timed poses (or the simulator
            gives the pose), else the time from the nearest known pose; `null`
            before any pose is known (the identity is used).
        pose_extrapolated:
          type: boolean
          description: The pose was extrapolated past the newest known one with the last two poses' velocity, for at most 50 ms (then held).
        stuck_sensors:
          type: array
          items: {type: integer, minimum: 0, maximum: 3}
          uniqueItems: true
          description: |
            Sensors (indices into the finger's four ADC counts, in the
            model's sensor order) whose count has not moved for 50 ms while
            another sensor of their joint kept moving. A joint with a stuck
            sensor is treated as out of range (no force from it, no live
            localisation) until the sensor moves again.
