// api/examples/browser.html against a running daemon, in headless Chromium
// (Debian's /usr/bin/chromium, driven by playwright-core). The page is
// opened as a file:// URL with ?url=ws://…/v1/stream&token=…; the test
// waits until every finger shows live estimates and the hand's state, and
// checks that the numbers move (seq increases) at about the asked rate.
//
// Environment: HANDD_URL (http://127.0.0.1:PORT), HANDD_TOKEN (optional),
// SCREENSHOT (optional: where to save a PNG of the page).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
const page = path.resolve(here, '../../api/examples/browser.html');
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
  '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'];

test('browser.html shows live estimates of every finger', { timeout: 60000 }, async () => {
  const base = process.env.HANDD_URL;
  assert.ok(base, 'HANDD_URL is set');
  const ws = base.replace(/^http/, 'ws') + '/v1/stream';
  const u = pathToFileURL(page);
  u.searchParams.set('url', ws);
  if (process.env.HANDD_TOKEN) u.searchParams.set('token', process.env.HANDD_TOKEN);
  u.searchParams.set('rate_hz', '20');

  const profile = mkdtempSync(path.join(tmpdir(), 'handd-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: '/usr/bin/chromium',
    headless: true,
    args: CHROMIUM_ARGS,
  });
  try {
    const p = context.pages()[0] || await context.newPage();
    const errors = [];
    p.on('pageerror', (e) => errors.push(String(e)));
    await p.goto(u.href);
    await p.waitForFunction(() => document.getElementById('conn').dataset.state === 'open', null, { timeout: 15000 });
    // Every finger of the hello has a row with a seq, and the status came.
    await p.waitForFunction(() => {
      const rows = [...document.querySelectorAll('#fingers tr')];
      return rows.length > 0 && rows.every((r) => r.querySelector('[data-k=seq]').textContent !== '')
        && document.getElementById('hand-state').textContent !== '?';
    }, null, { timeout: 15000 });
    const first = await p.evaluate(() => JSON.parse(JSON.stringify(window.handd)));
    await p.waitForTimeout(2000);
    const second = await p.evaluate(() => JSON.parse(JSON.stringify(window.handd)));
    const fingers = Object.keys(second.fingers);
    assert.ok(fingers.length >= 1, 'estimates of at least one finger');
    for (const f of fingers) {
      const grew = second.fingers[f].seq - first.fingers[f].seq;
      // 20 Hz for 2 s: about 40 new messages per finger.
      assert.ok(grew >= 30 && grew <= 50, `finger ${f}: seq grew by ${grew} in 2 s at 20 Hz`);
    }
    const shown = await p.$$eval('#fingers tr', (rows) => rows.map((r) => [...r.children].map((c) => c.textContent)));
    console.log(`browser.html: ${second.received} estimates, ${second.connections} connection(s); rows ${JSON.stringify(shown)}`);
    assert.equal(second.connections, 1);
    assert.deepEqual(errors, [], 'no script errors');
    assert.equal(await p.textContent('#error'), '', 'no error from the daemon');
    if (process.env.SCREENSHOT) await p.screenshot({ path: process.env.SCREENSHOT });
  } finally {
    await context.close();
    rmSync(profile, { recursive: true, force: true });
  }
});
