openapi: 3.1.0
info:
  title: handd stateless compute API
  version: 0.1.0
  license:
    name: MIT OR Apache-2.0
    identifier: MIT OR Apache-2.0
  description: |
    The four stateless compute requests of handd (DESIGN.md §5): joint-sensor
    calibration (paper §2, eq. 1–2), contact force (paper §5), contact
    localisation (paper §4, algorithm 4.1.1) and surface tracing (paper §3).
    Each takes recorded data in one JSON body and answers with one JSON body;
    nothing is stored and no device is touched.

    Today these bodies are answered on the command line by
    `handd compute <kind> [FILE]` (`kind` one of `calibration`, `force`,
    `localize`, `trace`; the body is read from FILE or standard input, the
    answer printed on standard output; `--model FILE` or `HANDD_MODEL` sets
    the default hand model). The daemon will serve the same bodies over HTTP
    at the paths below. This document describes only these four endpoints.

    Conventions (DESIGN.md §1): SI units everywhere — metres (m), radians
    (rad), newtons (N), newton-metres (N·m), seconds (s), volts (V). Some
    answers add `*_deg` / `*_mm` copies beside the SI values, never instead
    of them. Vectors are `[x, y, z]`; rotations are unit quaternions
    `{"x","y","z","w"}`; a pose is `{"position", "orientation"}`; matrices
    are arrays of rows. A joint deflection is a rotation vector θ in the
    joint's rest frame (x along the link toward the tip = twist, y = flexion,
    z = pad normal = abduction), rotation `exp([θ]×)`.

    Every request may carry a `model` (a full hand model); without it the
    default model is used (the daemon's current model; on the command line
    the `--model` file or the built-in SDM-like hand). The calibration
    request accepts a `model` and ignores it.

    Errors are `{"error": {"code", "message"}}`. Status codes: **400** with
    code `invalid_request` for a body that is malformed or inconsistent
    (unknown or missing keys, wrong lengths, non-finite numbers, a finger or
    link that does not exist, …); **422** with code `unsolvable` for a
    well-formed body whose data admit no answer (a singular least-squares
    fit, a failed clock sync, no excitation, a singular stiffness, a shape
    fit that does not converge to a bounded shape). The command line prints
    the same `code: message` on standard error and exits with status 1.
servers:
  - url: http://127.0.0.1:8080
    description: a local daemon (loopback)
tags:
  - name: compute
    description: Stateless computations on recorded data.
paths:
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
        '422':
          $ref: '#/components/responses/Unsolvable'
components:
  responses:
    InvalidRequest:
      description: |
        The body is malformed or inconsistent (code `invalid_request`); the
        message names the offending field.
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/ErrorBody'
          example:
            error:
              code: invalid_request
              message: 'joints: expected 2 rotation vectors (one per link), got 1'
    Unsolvable:
      description: |
        The body is well formed but its data admit no answer (code
        `unsolvable`).
      content:
        application/json:
          schema:
            $ref: '#/components/schemas/ErrorBody'
          example:
            error:
              code: unsolvable
              message: 'fit: the points are collinear (seen along the axis, for a circle fit)'
  schemas:
    ErrorBody:
      type: object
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
              enum: [invalid_request, unsolvable]
              description: Stable, machine-readable.
            message:
              type: string
              description: What is wrong and what to fix, for people.

    # ---- geometry (DESIGN.md §1) ----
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

    # ---- hand model (DESIGN.md §1) ----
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
    ActuatorLimits:
      type: object
      additionalProperties: false
      description: Limits of the single tendon actuator; when omitted, 0–0.03 m, 1.5 A, 20 N.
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

    # ---- calibration ----
    CalibrationRequest:
      type: object
      description: |
        Sensor voltages and tracker truth of one joint. Unknown keys are
        ignored. Sample and truth times must be finite and strictly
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
            (the paper's string pull) by cross-correlation.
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
          $ref: '#/components/schemas/HandModel'
          description: Accepted for uniformity with the other requests and ignored.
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
        full third-order expansion in V0, V1 (9 terms). Or an explicit list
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
      description: The calibration report (DESIGN.md §5 keys and extras) and the fitted calibration.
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
          description: 'Peak normalised cross-correlation of `sync: auto` (dimensionless), else `null`.'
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
          $ref: '#/components/schemas/HandModel'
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
          description: The finger touching one fixed object point, the hand perturbed between readings.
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
        model:
          $ref: '#/components/schemas/HandModel'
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
      required: [candidates, best, omitted, pruned]
      properties:
        candidates:
          type: array
          description: Ranked; consistent candidates by `score`, then rejected ones, those that passed more tests first.
          items: {$ref: '#/components/schemas/Candidate'}
        best:
          type: [integer, 'null']
          minimum: 0
          description: Index in `candidates` of the best consistent candidate, or `null`.
        omitted:
          type: integer
          minimum: 0
          description: Face tuples tested in full but not listed (beyond `max_candidates`).
        pruned:
          type: integer
          minimum: 0
          description: Face tuples discarded by the pairwise pre-test (3 or more readings).
    Candidate:
      type: object
      description: One face tuple (one face per reading) and what the tests made of it.
      required: [faces, kind, point, segment, geometric_residual, force, force_residual,
                 consistent, rejected_because, stage, forces, unobservable, force_residuals,
                 point_link, score]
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
          description: '`(geometric_residual / extent_tolerance)² + (force_residual / angle_tolerance)²` (dimensionless); lower is better.'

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
            Which hand pose a traced point is paired with: `sample`, each
            sample's own (the paper's method); `window_centre`, the pose at
            the centre of the averaging window (removes the averaging lag).
        model:
          $ref: '#/components/schemas/HandModel'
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
