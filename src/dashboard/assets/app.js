// handd dashboard: a client of the public API and /v1/stream only.
// Estimates are subscribed at RATE_HZ per finger (the stream decimates
// exactly), so the page stays light whatever the sensor rate; plots redraw
// at DRAW_HZ. Data older than STALE_S is shown as stale.
'use strict';

const RATE_HZ = 50;
const DRAW_HZ = 10;
const WINDOW_S = 10;
const STALE_S = 1.0;
const DEG = 180 / Math.PI;

const params = new URLSearchParams(location.search);
let token = params.get('token') || sessionStorage.getItem('handd-token') || '';
const $ = (id) => document.getElementById(id);

// Counters the browser test reads.
const stats = { frames: 0, estimates: 0, status: 0, jobs: 0, reconnects: 0, draws: 0 };
window.handd = stats;

// ---------------------------------------------------------------- HTTP --
async function api(method, path, body) {
  const headers = {};
  if (token) headers.Authorization = 'Bearer ' + token;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  const r = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  if (r.status === 401) {
    $('token-bar').hidden = false;
    throw new Error('this daemon needs a token: enter it above');
  }
  const isJson = (r.headers.get('content-type') || '').includes('json');
  const v = isJson ? await r.json() : await r.text();
  if (!r.ok) throw new Error(v && v.error ? `${v.error.code}: ${v.error.message}` : `HTTP ${r.status}`);
  return v;
}

function say(text, kind) {
  const m = $('message');
  m.textContent = text || '';
  m.className = kind || 'bad';
}

async function act(fn) {
  try {
    say('');
    return await fn();
  } catch (e) {
    say(String(e.message || e));
    return undefined;
  }
}

// ---------------------------------------------------------- 3D helpers --
const qmul = (a, b) => ({
  w: a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
  x: a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
  y: a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
  z: a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
});
const qconj = (q) => ({ w: q.w, x: -q.x, y: -q.y, z: -q.z });
function qrot(q, v) {
  const p = qmul(qmul(q, { w: 0, x: v[0], y: v[1], z: v[2] }), qconj(q));
  return [p.x, p.y, p.z];
}
function expmap(r) {
  const a = Math.hypot(r[0], r[1], r[2]);
  if (a < 1e-12) return { w: 1, x: r[0] / 2, y: r[1] / 2, z: r[2] / 2 };
  const s = Math.sin(a / 2) / a;
  return { w: Math.cos(a / 2), x: r[0] * s, y: r[1] * s, z: r[2] * s };
}
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const norm = (a) => Math.hypot(a[0], a[1], a[2]);
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const compose = (A, B) => ({ p: add(A.p, qrot(A.q, B.p)), q: qmul(A.q, B.q) });
const apply = (T, v) => add(T.p, qrot(T.q, v));

// The link frames of a finger in the hand frame (the frame chain: each link's
// frame is its joint's rest pose in the parent, rotated by exp(θ)).
function linkFrames(finger, joints) {
  let T = { p: [0, 0, 0], q: { w: 1, x: 0, y: 0, z: 0 } };
  return finger.links.map((link, k) => {
    const rest = { p: link.joint.position, q: link.joint.orientation };
    T = compose(compose(T, rest), { p: [0, 0, 0], q: expmap((joints && joints[k]) || [0, 0, 0]) });
    return T;
  });
}

// ------------------------------------------------------------- plots --
class Plot {
  constructor(parent, caption, series, unit, minSpan) {
    const box = document.createElement('div');
    box.className = 'plot-box';
    this.canvas = document.createElement('canvas');
    this.canvas.width = 300;
    this.canvas.height = 140;
    this.canvas.className = 'plot';
    const cap = document.createElement('div');
    cap.className = 'caption';
    cap.textContent = caption;
    box.append(cap, this.canvas);
    parent.append(box);
    this.box = box;
    this.series = series; // [{name, color}]
    this.unit = unit;
    this.minSpan = minSpan;
    const n = Math.ceil(WINDOW_S * RATE_HZ * 1.2);
    this.n = n;
    this.t = new Float64Array(n);
    this.v = series.map(() => new Float64Array(n));
    this.head = 0;
    this.len = 0;
  }

  push(t, values) {
    this.t[this.head] = t;
    values.forEach((x, i) => { this.v[i][this.head] = x; });
    this.head = (this.head + 1) % this.n;
    this.len = Math.min(this.len + 1, this.n);
  }

  draw(now, stale) {
    const c = this.canvas.getContext('2d');
    const W = this.canvas.width, H = this.canvas.height, L = 34;
    c.clearRect(0, 0, W, H);
    this.box.classList.toggle('stale-data', stale);
    let lo = Infinity, hi = -Infinity;
    const idx = [];
    for (let k = 0; k < this.len; k++) {
      const i = (this.head - this.len + k + this.n) % this.n;
      if (now - this.t[i] <= WINDOW_S) idx.push(i);
    }
    for (const i of idx) for (const s of this.v) { lo = Math.min(lo, s[i]); hi = Math.max(hi, s[i]); }
    if (!isFinite(lo)) { lo = 0; hi = this.minSpan; }
    if (hi - lo < this.minSpan) { const m = (hi + lo) / 2; lo = m - this.minSpan / 2; hi = m + this.minSpan / 2; }
    const x = (t) => L + (W - L - 4) * (1 - (now - t) / WINDOW_S);
    const y = (v) => H - 14 - (H - 22) * (v - lo) / (hi - lo);
    c.strokeStyle = '#d9dde5';
    c.fillStyle = '#6b7385';
    c.font = '10px system-ui';
    c.beginPath();
    c.moveTo(L, 4); c.lineTo(L, H - 14); c.lineTo(W - 4, H - 14);
    c.stroke();
    c.fillText(hi.toFixed(2), 2, 12);
    c.fillText(lo.toFixed(2), 2, H - 16);
    c.fillText(`${this.unit}   −${WINDOW_S} s … now`, L + 4, H - 2);
    if (lo < 0 && hi > 0) {
      c.beginPath(); c.moveTo(L, y(0)); c.lineTo(W - 4, y(0)); c.stroke();
    }
    this.series.forEach((s, si) => {
      c.strokeStyle = s.color;
      c.lineWidth = 1.5;
      c.beginPath();
      idx.forEach((i, k) => { const px = x(this.t[i]), py = y(this.v[si][i]); if (k) c.lineTo(px, py); else c.moveTo(px, py); });
      c.stroke();
      c.fillStyle = s.color;
      c.fillText(s.name, W - 60, 12 + 11 * si);
    });
  }
}

// -------------------------------------------------------------- state --
const view = {
  model: null,
  hand: null,
  handAt: 0,
  latest: [],
  latestAt: [],
  jointPlots: [],
  forcePlots: [],
  fingerCanvases: [],
  jobs: new Map(),
  following: new Set(),
  trace: null, // {job, points: [[x,y,z]], target, fit}
  calibrations: [],
};

function setupFingers(model) {
  const jp = $('joint-plots'), fp = $('force-plots'), fv = $('finger-views');
  jp.replaceChildren(); fp.replaceChildren(); fv.replaceChildren();
  view.jointPlots = []; view.forcePlots = []; view.fingerCanvases = [];
  model.fingers.forEach((f, i) => {
    view.jointPlots.push(new Plot(jp, `finger ${i} (${f.name})`, [
      { name: 'base flex', color: '#2b6cb0' },
      { name: 'base abd', color: '#38a169' },
      { name: 'distal flex', color: '#d69e2e' },
    ], '°', 1.0));
    view.forcePlots.push(new Plot(fp, `finger ${i} (${f.name})`, [{ name: '|F|', color: '#c53030' }], 'N', 0.2));
    const box = document.createElement('div');
    box.className = 'plot-box';
    const cap = document.createElement('div');
    cap.className = 'caption';
    cap.textContent = `finger ${i} (${f.name})`;
    const c = document.createElement('canvas');
    c.width = 260; c.height = 200; c.className = 'plot';
    box.append(cap, c);
    fv.append(box);
    view.fingerCanvases.push({ box, canvas: c });
  });
}

// ------------------------------------------------------------- stream --
let ws = null;
let backoff = 500;

function connect() {
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const q = token ? `?token=${encodeURIComponent(token)}` : '';
  ws = new WebSocket(`${proto}//${location.host}/v1/stream${q}`);
  $('link').textContent = 'stream: connecting';
  ws.onopen = () => {
    backoff = 500;
    $('link').textContent = 'stream: live';
    $('link').classList.remove('stale');
    ws.send(JSON.stringify({ op: 'subscribe', topics: ['estimate'], rate_hz: RATE_HZ }));
    ws.send(JSON.stringify({ op: 'subscribe', topics: ['status', 'job'] }));
  };
  ws.onmessage = (ev) => {
    stats.frames++;
    const v = JSON.parse(ev.data);
    for (const m of Array.isArray(v) ? v : [v]) onMessage(m);
  };
  ws.onclose = () => {
    $('link').textContent = 'stream: reconnecting…';
    $('link').classList.add('stale');
    stats.reconnects++;
    setTimeout(connect, backoff);
    backoff = Math.min(backoff * 2, 5000);
  };
  ws.onerror = () => ws.close();
}

function onMessage(m) {
  if (m.op === 'error') { say(`stream: ${m.code}: ${m.message}`); return; }
  if (m.op) return; // hello, subscribed, dropped, ok
  const now = performance.now() / 1000;
  if (m.topic === 'estimate') {
    stats.estimates++;
    const e = m.data, f = e.finger;
    view.latest[f] = e;
    view.latestAt[f] = now;
    const j = e.joints;
    if (view.jointPlots[f]) view.jointPlots[f].push(now, [j[0][1] * DEG, j[0][2] * DEG, ((j[1] || [0, 0])[1]) * DEG]);
    if (view.forcePlots[f]) view.forcePlots[f].push(now, [e.force_magnitude || 0]);
    const tr = view.trace;
    if (tr && tr.running && tr.finger === f && e.contact === 'contact' && e.contact_point) {
      tr.points.push(e.contact_point.point_world);
    }
  } else if (m.topic === 'status') {
    stats.status++;
    view.hand = m.data;
    view.handAt = now;
  } else if (m.topic === 'job') {
    stats.jobs++;
    onJob(m.data);
  }
}

// -------------------------------------------------------------- jobs --
function onJob(j) {
  view.jobs.set(j.id, j);
  if (j.kind === 'trace') {
    if (!view.trace || view.trace.job !== j.id) {
      view.trace = { job: j.id, finger: j.params.finger, points: [], target: j.params.target, fit: null, running: false };
    }
    view.trace.running = j.status === 'running';
    if (j.status === 'succeeded' && j.result) {
      view.trace.fit = j.result.fit;
      if (Array.isArray(j.result.points) && j.result.points.length) view.trace.points = j.result.points;
      const d = j.result.diameter_mm;
      $('trace-result').innerHTML = `fitted diameter <span id="trace-diameter" class="good">${Number(d).toFixed(2)} mm</span>` +
        ` · RMS ${Number((j.result.fit || {}).rms_residual_mm).toFixed(2)} mm`;
    } else if (j.status === 'failed' || j.status === 'cancelled') {
      $('trace-result').innerHTML = `<span class="bad">trace ${j.status}${j.error ? ': ' + j.error.message : ''}</span>`;
    } else {
      $('trace-result').textContent = `${j.status} · ${Math.round(100 * j.progress)} % · ${j.message || ''}`;
    }
  }
  if (j.kind === 'calibration' && j.status === 'succeeded') loadCalibrations();
  if (['succeeded', 'failed', 'cancelled'].includes(j.status)) view.following.delete(j.id);
  renderJobs();
}

function renderJobs() {
  const rows = [...view.jobs.values()].sort((a, b) => b.id - a.id).slice(0, 12);
  const tb = $('jobs-table').querySelector('tbody');
  tb.replaceChildren(...rows.map((j) => {
    const tr = document.createElement('tr');
    tr.dataset.job = j.id;
    tr.dataset.status = j.status;
    const live = j.status === 'queued' || j.status === 'running';
    const msg = j.error ? `${j.error.code}: ${j.error.message}` : (j.message || '');
    tr.innerHTML = `<td>${j.id}</td><td>${j.kind}</td><td class="${j.status === 'succeeded' ? 'good' : j.status === 'failed' ? 'bad' : ''}">${j.status}</td>` +
      `<td>${Math.round(100 * (j.progress || 0))} % <span class="muted">${escapeHtml(msg)}</span></td><td></td>`;
    if (live) {
      const b = document.createElement('button');
      b.textContent = 'Cancel';
      b.onclick = () => act(() => api('POST', `/v1/jobs/${j.id}/cancel`));
      tr.lastChild.append(b);
    }
    return tr;
  }));
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c]));
}

const TEMPLATES = {
  calibration: (f) => ({ kind: 'calibration', finger: f, joint: 0, duration_s: 10, activate: true }),
  tare: (f) => ({ kind: 'tare', finger: f }),
  trace: (f) => ({ kind: 'trace', finger: f, target: { kind: 'cylinder', center: [0.30, 0, 0.10], axis: [0, 0, 1], radius: 0.07 }, passes: 3 }),
  localize: (f) => ({ kind: 'localize', finger: f, approach: { point: [0.181, 0.105, 0.074], direction: [-0.5, 0, -0.866] } }),
  grasp: () => ({ kind: 'grasp', hold_s: 2 }),
};

function fillTemplate() {
  const kind = $('job-kind').value;
  const f = Number($('job-finger').value) || 0;
  $('job-body').value = JSON.stringify(TEMPLATES[kind](f), null, 1);
}

async function startJob(ev) {
  ev.preventDefault();
  let body;
  try { body = JSON.parse($('job-body').value); } catch (e) { say(`job parameters: ${e.message}`); return; }
  const r = await act(() => api('POST', '/v1/jobs', body));
  if (r) {
    say(`job ${r.id} ${r.status}`, 'good');
    view.following.add(r.id);
    const j = await act(() => api('GET', `/v1/jobs/${r.id}`));
    if (j) onJob(j);
  }
}

// The page renews the lease of the jobs it started while it is open: close
// it and a motion job stops when its lease lapses.
async function followJobs() {
  for (const id of [...view.following]) {
    const j = await act(() => api('GET', `/v1/jobs/${id}`));
    if (j) onJob(j);
  }
}

async function loadCalibrations() {
  const r = await act(() => api('GET', '/v1/calibrations'));
  if (!r) return;
  view.calibrations = r.calibrations.filter((c) => c.active);
  const div = $('calibrations');
  if (!view.calibrations.length) { div.innerHTML = '<p class="warn">No active calibration: joints read zero. Run a calibration job.</p>'; }
  else {
    div.innerHTML = '<table><thead><tr><th>finger</th><th>joint</th><th>id</th><th>mean |err| ° x / y / z</th><th>max ° x / y / z</th></tr></thead><tbody>' +
      view.calibrations.map((c) => {
        const pa = (c.report && c.report.per_axis) || [];
        const f = (k) => pa.map((a) => (a[k] * DEG).toFixed(2)).join(' / ');
        return `<tr data-calibration="${c.id}"><td>${c.finger}</td><td>${c.joint}</td><td>${c.id}</td><td>${f('mean_abs_error')}</td><td>${f('max_abs_error')}</td></tr>`;
      }).join('') + '</tbody></table>';
  }
  drawResiduals();
}

function drawResiduals() {
  const c = $('residuals').getContext('2d');
  const W = c.canvas.width, H = c.canvas.height;
  c.clearRect(0, 0, W, H);
  const cals = view.calibrations;
  if (!cals.length) return;
  const bars = [];
  cals.forEach((cal) => ((cal.report && cal.report.per_axis) || []).forEach((a, k) => {
    bars.push({ label: `f${cal.finger}j${cal.joint} ${'xyz'[k]}`, mean: a.mean_abs_error * DEG, max: a.max_abs_error * DEG });
  }));
  const top = Math.max(0.5, ...bars.map((b) => b.max));
  const bw = (W - 30) / bars.length;
  c.font = '10px system-ui';
  bars.forEach((b, i) => {
    const x = 30 + i * bw;
    const h = (v) => (H - 30) * v / top;
    c.fillStyle = '#bee3f8'; c.fillRect(x + 2, H - 20 - h(b.max), bw - 4, h(b.max));
    c.fillStyle = '#2b6cb0'; c.fillRect(x + 2, H - 20 - h(b.mean), bw - 4, h(b.mean));
    c.fillStyle = '#6b7385'; c.fillText(b.label, x + 2, H - 6);
  });
  c.fillStyle = '#6b7385';
  c.fillText(`${top.toFixed(2)}°`, 0, 10);
  c.fillText('dark: mean |error|, light: max (vs truth)', 34, 10);
}

// ------------------------------------------------------------ drawing --
function drawStatus(now) {
  const h = view.hand;
  const stale = !h || now - view.handAt > STALE_S;
  const badge = $('state');
  if (h) {
    badge.textContent = stale ? `${h.state} (stale)` : h.state;
    badge.dataset.state = h.state;
    $('source').textContent = `source: ${h.source}`;
  }
  badge.classList.toggle('stale', stale);
  document.body.dataset.state = h ? h.state : 'unknown';
  if (!h) return;
  const rows = [
    ['hand state', h.state + (h.fault ? ` (fault ${h.fault})` : '')],
    ['actuator', h.actuator ? `${h.actuator.state}, ${h.actuator.position.toFixed(2)} mm, ${h.actuator.current.toFixed(2)} A${h.actuator.faults.length ? ', faults ' + h.actuator.faults.join(' ') : ''}` : '—'],
    ['bus', `${h.bus.frames} frames, ${h.bus.error_frames} error, ${h.bus.undecodable} undecodable, ${h.bus.sync_gaps} SYNC gaps, ${h.bus.bus_off_events} bus-off${h.bus.error ? ', ERROR ' + h.bus.error : ''}`],
    ['hand pose', h.hand_pose ? h.hand_pose.position.map((x) => x.toFixed(3)).join(', ') + ' m' : '—'],
  ];
  $('status-table').querySelector('tbody').innerHTML = rows.map(([k, v]) => `<tr><th>${k}</th><td>${escapeHtml(v)}</td></tr>`).join('');
  $('finger-table').querySelector('tbody').innerHTML = h.fingers.map((f) => {
    const e = view.latest[f.index];
    const cls = f.stale ? 'bad' : f.link_health < 0.99 ? 'warn' : 'good';
    return `<tr><td>${f.index} ${escapeHtml(f.name)}</td><td class="${cls}">${(100 * f.link_health).toFixed(1)} %</td><td>${f.frames}</td><td>${f.gaps}</td>` +
      `<td class="${f.stale ? 'bad' : ''}">${f.stale ? 'STALE' : 'no'}</td><td>${f.contact ? '<b>contact</b>' : '—'}</td>` +
      `<td>${e && e.force_magnitude != null ? e.force_magnitude.toFixed(3) : '—'}</td></tr>`;
  }).join('');
}

function drawFinger(i, now) {
  const { box, canvas } = view.fingerCanvases[i];
  const finger = view.model.fingers[i];
  const e = view.latest[i];
  const stale = !e || now - view.latestAt[i] > STALE_S || e.quality.stale;
  box.classList.toggle('stale-data', stale);
  const c = canvas.getContext('2d');
  const W = canvas.width, H = canvas.height;
  c.clearRect(0, 0, W, H);
  // Hand frame x (along the finger) to the right, z up; metres to pixels.
  const s = 1400, ox = 30, oz = 70;
  const px = (p) => [ox + s * p[0], oz - s * p[2]];
  const frames = linkFrames(finger, e && e.joints);
  c.lineWidth = 1.5;
  finger.links.forEach((link, k) => {
    const T = frames[k], b = link.box;
    const corners = [[b.min[0], 0, b.min[2]], [b.max[0], 0, b.min[2]], [b.max[0], 0, b.max[2]], [b.min[0], 0, b.max[2]]].map((v) => px(apply(T, v)));
    c.fillStyle = e && e.contact_point && e.contact_point.link === link.name ? '#fed7d7' : '#e2e8f0';
    c.strokeStyle = '#4a5568';
    c.beginPath();
    corners.forEach(([x, y], n) => (n ? c.lineTo(x, y) : c.moveTo(x, y)));
    c.closePath(); c.fill(); c.stroke();
    const [jx, jy] = px(T.p);
    c.fillStyle = '#1d2330';
    c.beginPath(); c.arc(jx, jy, 3, 0, 2 * Math.PI); c.fill();
  });
  c.fillStyle = '#6b7385';
  c.font = '10px system-ui';
  c.fillText(stale ? 'STALE' : (e.contact === 'contact' ? 'contact' : 'free'), 4, H - 6);
  if (!e || !e.contact_point) return;
  const k = finger.links.findIndex((l) => l.name === e.contact_point.link);
  if (k < 0) return;
  const cp = apply(frames[k], e.contact_point.point_link);
  const [cx, cy] = px(cp);
  c.fillStyle = '#c53030';
  c.beginPath(); c.arc(cx, cy, 4, 0, 2 * Math.PI); c.fill();
  if (e.force && view.hand && view.hand.hand_pose) {
    // World force into the hand frame; 40 mm per newton.
    const fh = qrot(qconj(view.hand.hand_pose.orientation), e.force);
    const tip = add(cp, scale(fh, 0.04));
    const [tx, ty] = px(tip);
    arrow(c, cx, cy, tx, ty, '#c53030');
    c.fillStyle = '#c53030';
    c.fillText(`${e.force_magnitude.toFixed(2)} N`, Math.min(W - 50, tx + 4), Math.max(12, ty));
  }
}

function arrow(c, x0, y0, x1, y1, color) {
  c.strokeStyle = color;
  c.lineWidth = 2;
  c.beginPath(); c.moveTo(x0, y0); c.lineTo(x1, y1); c.stroke();
  const a = Math.atan2(y1 - y0, x1 - x0);
  c.beginPath();
  c.moveTo(x1, y1);
  c.lineTo(x1 - 8 * Math.cos(a - 0.4), y1 - 8 * Math.sin(a - 0.4));
  c.lineTo(x1 - 8 * Math.cos(a + 0.4), y1 - 8 * Math.sin(a + 0.4));
  c.closePath(); c.fillStyle = color; c.fill();
}

function drawTrace() {
  const c = $('trace-view').getContext('2d');
  const W = c.canvas.width, H = c.canvas.height;
  c.clearRect(0, 0, W, H);
  const tr = view.trace;
  c.fillStyle = '#6b7385';
  c.font = '11px system-ui';
  if (!tr) { c.fillText('Start a trace job to see its contact points and the fitted circle here.', 10, 20); return; }
  const target = tr.target || {};
  const axis = (tr.fit && tr.fit.axis) || target.axis || [0, 0, 1];
  const center = (tr.fit && tr.fit.center) || target.center || [0, 0, 0];
  // A basis of the plane across the axis.
  const a = scale(axis, 1 / norm(axis));
  const ref = Math.abs(a[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
  const u = cross(a, ref), u1 = scale(u, 1 / norm(u)), v1 = cross(a, u1);
  const r = target.radius || 0.07;
  const sc = (Math.min(W, H) / 2 - 20) / (1.3 * r);
  const P = (p) => { const d = sub(p, center); return [W / 2 + sc * dot(d, u1), H / 2 - sc * dot(d, v1)]; };
  const circle = (cc, rad, color, dash) => {
    const [x, y] = P(cc);
    c.setLineDash(dash); c.strokeStyle = color; c.lineWidth = 1.5;
    c.beginPath(); c.arc(x, y, sc * rad, 0, 2 * Math.PI); c.stroke(); c.setLineDash([]);
  };
  if (target.center && target.radius) circle(target.center, target.radius, '#a0aec0', [5, 4]);
  c.fillStyle = '#2b6cb0';
  const step = Math.max(1, Math.floor(tr.points.length / 3000));
  for (let i = 0; i < tr.points.length; i += step) {
    const [x, y] = P(tr.points[i]);
    c.fillRect(x - 1, y - 1, 2, 2);
  }
  if (tr.fit && tr.fit.center && tr.fit.radius) circle(tr.fit.center, tr.fit.radius, '#c53030', []);
  c.fillStyle = '#6b7385';
  c.fillText(`job ${tr.job}: ${tr.points.length} contact points${tr.fit ? ' · red: fitted circle' : ''} · dashed: guess`, 8, H - 8);
}

function draw() {
  if (!view.model) return;
  const now = performance.now() / 1000;
  stats.draws++;
  view.jointPlots.forEach((p, i) => p.draw(now, !view.latest[i] || now - view.latestAt[i] > STALE_S));
  view.forcePlots.forEach((p, i) => p.draw(now, !view.latest[i] || now - view.latestAt[i] > STALE_S));
  view.fingerCanvases.forEach((_, i) => drawFinger(i, now));
  drawStatus(now);
  drawTrace();
  document.body.dataset.estimates = String(stats.estimates);
}

// -------------------------------------------------------------- start --
async function start() {
  $('estop').onclick = async () => {
    // The stream carries the stop too when HTTP is slow; both are fine.
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ op: 'command', command: 'estop' }));
    const h = await act(() => api('POST', '/v1/hand/estop'));
    if (h) { view.hand = h; view.handAt = performance.now() / 1000; say('emergency stop sent', 'warn'); }
  };
  for (const cmd of ['enable', 'disable', 'recover']) {
    $(cmd).onclick = async () => {
      const h = await act(() => api('POST', `/v1/hand/${cmd}`));
      if (h) { view.hand = h; view.handAt = performance.now() / 1000; }
    };
  }
  $('token-save').onclick = () => {
    token = $('token').value.trim();
    sessionStorage.setItem('handd-token', token);
    $('token-bar').hidden = true;
    boot();
    if (ws) ws.close();
  };
  $('job-kind').onchange = fillTemplate;
  $('job-finger').onchange = fillTemplate;
  $('job-form').onsubmit = startJob;
  fillTemplate();
  setInterval(draw, 1000 / DRAW_HZ);
  setInterval(followJobs, 5000);
  await boot();
  connect();
}

async function boot() {
  const model = await act(() => api('GET', '/v1/model'));
  if (!model) return;
  view.model = model;
  $('job-finger').max = String(model.fingers.length - 1);
  setupFingers(model);
  const jobs = await act(() => api('GET', '/v1/jobs?limit=12'));
  if (jobs) jobs.jobs.forEach(onJob);
  loadCalibrations();
}

start();
