// The dashboard in headless Chromium against running daemons (simulated
// hand): plots update, calibration and trace jobs start from the page, the
// fitted diameter appears, e-stop changes the hand's state, the page's CPU
// stays under half a core while the hand streams at 1 kHz, and a daemon
// with a token gets the token from the page.
//
//   node dashboard.mjs URL TOKEN_URL TOKEN SCREENSHOT_DIR
import { chromium } from 'playwright-core';
import { readFileSync, readdirSync, mkdirSync } from 'node:fs';

const [url, tokenUrl, token, shots] = process.argv.slice(2);
if (!url || !shots) {
  console.error('usage: node dashboard.mjs URL TOKEN_URL TOKEN SCREENSHOT_DIR');
  process.exit(2);
}
mkdirSync(shots, { recursive: true });
const t0 = Date.now();
const log = (m) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)} s] ${m}`);
const fail = (m) => { console.error(`dashboard test FAILED: ${m}`); process.exitCode = 1; throw new Error(m); };

// CPU seconds (user + system) of all descendants of a process (the
// browser's processes are children of this node process).
function cpuSeconds(root) {
  const hz = 100; // USER_HZ on Linux
  const procs = [];
  for (const d of readdirSync('/proc')) {
    if (!/^\d+$/.test(d)) continue;
    try {
      const s = readFileSync(`/proc/${d}/stat`, 'utf8');
      const f = s.slice(s.lastIndexOf(')') + 2).split(' ');
      procs.push({ pid: Number(d), ppid: Number(f[1]), cpu: (Number(f[11]) + Number(f[12])) / hz });
    } catch { /* gone */ }
  }
  const keep = new Set([root]);
  let grew = true;
  while (grew) {
    grew = false;
    for (const p of procs) if (!keep.has(p.pid) && keep.has(p.ppid)) { keep.add(p.pid); grew = true; }
  }
  return procs.filter((p) => keep.has(p.pid) && p.pid !== root).reduce((a, p) => a + p.cpu, 0);
}

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
    '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
const pid = process.pid;
let ok = false;
try {
  const page = await browser.newPage({ viewport: { width: 1500, height: 1700 } });
  page.on('pageerror', (e) => fail(`page error: ${e.message}`));
  await page.goto(url);
  await page.waitForFunction(() => Number(document.body.dataset.estimates || 0) > 200, null, { timeout: 15000 });
  const n1 = await page.evaluate(() => window.handd.estimates);
  await page.waitForTimeout(1000);
  const n2 = await page.evaluate(() => window.handd.estimates);
  const rate = n2 - n1;
  log(`estimates per second on the page: ${rate} (4 fingers at 50 Hz)`);
  if (rate < 150) fail(`the plots are not updating (${rate} estimates/s)`);
  // The plots have ink: some pixel of the first joint plot is not blank.
  const inked = await page.evaluate(() => {
    const c = document.querySelector('#joint-plots canvas');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
    return n;
  });
  if (inked < 200) fail(`the joint plot is blank (${inked} pixels)`);
  await page.screenshot({ path: `${shots}/1-live.png`, fullPage: true });

  // CPU of the whole browser (all its processes) over 10 s of streaming.
  const c0 = cpuSeconds(pid), w0 = Date.now();
  await page.waitForTimeout(10000);
  const cpu = (cpuSeconds(pid) - c0) / ((Date.now() - w0) / 1000);
  log(`browser CPU while streaming: ${(100 * cpu).toFixed(1)} % of one core`);
  if (cpu >= 0.5) fail(`the page uses ${(100 * cpu).toFixed(1)} % of a core`);

  // Enable, calibrate both joints of finger 0 from the page, then trace.
  await page.click('#enable');
  await page.waitForFunction(() => document.body.dataset.state === 'enabled', null, { timeout: 15000 });
  async function job(kind, body, timeout) {
    await page.selectOption('#job-kind', kind);
    await page.fill('#job-body', JSON.stringify(body));
    const before = await page.evaluate(() => Math.max(0, ...[...document.querySelectorAll('#jobs-table tr[data-job]')].map((r) => Number(r.dataset.job))));
    await page.click('#job-start');
    await page.waitForFunction((b) => [...document.querySelectorAll('#jobs-table tr[data-job]')].some((r) => Number(r.dataset.job) > b), before, { timeout: 20000 });
    const id = await page.evaluate(() => Math.max(...[...document.querySelectorAll('#jobs-table tr[data-job]')].map((r) => Number(r.dataset.job))));
    await page.waitForFunction((i) => {
      const r = document.querySelector(`#jobs-table tr[data-job="${i}"]`);
      return r && ['succeeded', 'failed', 'cancelled'].includes(r.dataset.status);
    }, id, { timeout });
    const status = await page.getAttribute(`#jobs-table tr[data-job="${id}"]`, 'data-status');
    log(`${kind} job ${id}: ${status}`);
    if (status !== 'succeeded') fail(`${kind} job ${id} ${status}: ${await page.textContent(`#jobs-table tr[data-job="${id}"]`)}`);
    return id;
  }
  for (const joint of [0, 1]) {
    await job('calibration', { kind: 'calibration', finger: 0, joint, duration_s: 10, activate: true }, 60000);
  }
  await page.waitForSelector('#calibrations tr[data-calibration]', { timeout: 15000 });
  await page.selectOption('#job-kind', 'trace');
  const traceBody = JSON.parse(await page.inputValue('#job-body'));
  await job('trace', traceBody, 180000);
  await page.waitForSelector('#trace-diameter', { timeout: 15000 });
  const diameter = await page.textContent('#trace-diameter');
  log(`fitted diameter on the page: ${diameter}`);
  const mm = parseFloat(diameter);
  if (!(mm > 120 && mm < 134)) fail(`fitted diameter ${diameter} (the cylinder is 127 mm)`);
  await page.screenshot({ path: `${shots}/2-traced.png`, fullPage: true });

  // E-stop: the hand's state changes on the page.
  await page.click('#estop');
  await page.waitForFunction(() => document.body.dataset.state === 'estopped', null, { timeout: 10000 });
  const badge = await page.textContent('#state');
  log(`after e-stop the badge reads "${badge}"`);
  if (!badge.includes('estopped')) fail(`badge ${badge}`);
  await page.screenshot({ path: `${shots}/3-estopped.png`, fullPage: true });

  // A daemon with a token: the page asks for it, then streams.
  if (tokenUrl) {
    const p2 = await browser.newPage();
    p2.on('pageerror', (e) => fail(`page error (token daemon): ${e.message}`));
    await p2.goto(tokenUrl);
    await p2.waitForSelector('#token-bar:not([hidden])', { timeout: 15000 });
    await p2.fill('#token', token);
    await p2.click('#token-save');
    await p2.waitForFunction(() => Number(document.body.dataset.estimates || 0) > 100, null, { timeout: 15000 });
    log('token daemon: the page asked for the token and streams with it');
    await p2.screenshot({ path: `${shots}/4-token.png` });
  }
  ok = true;
} finally {
  await browser.close();
}
log(ok ? 'dashboard test passed' : 'dashboard test failed');
process.exit(ok ? 0 : 1);
