// Browser test of `pivot gui` (issue 7): the real simulator backend, the page in Debian's Chromium driven
// by playwright-core (headless, loopback only). Run by CTest as gui.browser:
//   node test/gui/browser.test.mjs --pivot build/apps/pivot [--chromium /usr/bin/chromium] [--out DIR]
// Steps: token refused/accepted; page loads and asks for the token; the live image updates; keys drive
// the arm and release stops it; capture two views; execute back to the first until converged; STOP
// mid-servo gives zero velocity.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import { mkdtempSync, mkdirSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import assert from 'node:assert/strict';

const here = path.dirname(fileURLToPath(import.meta.url));
const webDir = process.env.PIVOT_WEB_DIR || path.resolve(here, '../../web');
const require = createRequire(path.join(webDir, 'package.json'));
const { chromium } = require('playwright-core');

const args = Object.fromEntries(process.argv.slice(2).reduce((pairs, a, i, all) => {
  if (a.startsWith('--')) pairs.push([a.slice(2), all[i + 1]]);
  return pairs;
}, []));
const pivotBinary = args.pivot || path.resolve(here, '../../build/apps/pivot');
const chromiumPath = args.chromium || '/usr/bin/chromium';
const outDir = args.out || mkdtempSync(path.join(tmpdir(), 'pivot-gui-browser-'));
mkdirSync(outDir, { recursive: true });

const token = [...crypto.getRandomValues(new Uint8Array(16))].map((b) => b.toString(16).padStart(2, '0')).join('');
const graphDir = mkdtempSync(path.join(tmpdir(), 'pivot-gui-graph-'));
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const t0 = Date.now();
const step = (text) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)} s] ${text}`);

// ---- the server --------------------------------------------------------------------------------------
// The page is what is tested here, not the world: the `ideal` world renders about twice as fast as the
// default `realistic` one, so the camera-rate checks hold on a loaded 2-core CI machine.
const server = spawn(pivotBinary, ['gui', '--port', '0', '--token', token, '--graph', graphDir, '--web', webDir,
  '--conditions', 'ideal'],
  { stdio: ['ignore', 'pipe', 'pipe'] });
let serverLog = '';
server.stderr.on('data', (d) => { serverLog += d; });
const baseUrl = await new Promise((resolve, reject) => {
  let out = '';
  const timer = setTimeout(() => reject(new Error(`pivot gui did not start:\n${out}\n${serverLog}`)), 60000);
  server.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/serving (http:\/\/127\.0\.0\.1:\d+)\//);
    if (m) { clearTimeout(timer); resolve(m[1]); }
  });
  server.on('exit', (code) => reject(new Error(`pivot gui exited (${code}):\n${out}\n${serverLog}`)));
});
step(`pivot gui at ${baseUrl}`);

async function api(p, { method = 'GET', body, auth = true } = {}) {
  const headers = {};
  if (auth) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers['Content-Type'] = 'application/json';
  const r = await fetch(baseUrl + p, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const data = (r.headers.get('content-type') || '').includes('json') ? await r.json() : null;
  return { status: r.status, data };
}
const state = async () => (await api('/api/state')).data;
async function waitState(predicate, what, timeoutMs = 30000) {
  const until = Date.now() + timeoutMs;
  let s = await state();
  while (!predicate(s)) {
    if (Date.now() > until) throw new Error(`timed out waiting for ${what}; state: ${JSON.stringify(s)}`);
    await sleep(50);
    s = await state();
  }
  return s;
}

let browser;
let failed = false;
try {
  // ---- a request without the token is refused ----------------------------------------------------------
  for (const p of ['/api/state', '/api/graph', '/api/stream/endoscope.mjpg']) {
    assert.equal((await api(p, { auth: false })).status, 401, `${p} without token`);
  }
  assert.equal((await api('/api/stop', { method: 'POST', body: {}, auth: false })).status, 401);
  assert.equal((await api('/api/state')).status, 200);
  step('requests without the token: 401');

  browser = await chromium.launch({
    executablePath: chromiumPath,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
      '--disable-sync', '--no-first-run', '--disable-quic', '--disable-dev-shm-usage'],
  });
  const page = await browser.newPage({ viewport: { width: 1400, height: 950 } });
  page.on('pageerror', (e) => { console.error('page error:', e); failed = true; });
  page.on('console', (m) => { if (m.type() === 'error') console.error('page console:', m.text()); });

  // ---- the page loads without the token and asks for it ------------------------------------------------
  await page.goto(baseUrl + '/');
  await page.locator('#token-dialog').waitFor({ state: 'visible', timeout: 10000 });
  await page.fill('#token-input', token);
  await page.click('#token-form button[type=submit]');
  await page.locator('#control-text', { hasText: /^controlling$/ }).waitFor({ timeout: 10000 });
  await page.locator('#state[data-state="idle"]').waitFor({ timeout: 10000 });
  // The paper's servo: no options beyond it to show (the state has polled: the page is idle).
  assert.equal(await page.locator('#servo-options').isHidden(), true);
  step('page loaded, token accepted, controlling');

  // ---- the live image updates ----------------------------------------------------------------------------
  await page.waitForFunction(() => document.getElementById('live').naturalWidth > 0, null, { timeout: 20000 });
  await page.waitForFunction(() => document.getElementById('overview').naturalWidth > 0, null, { timeout: 20000 });
  const shotA = await page.locator('#live').screenshot();
  await sleep(400);
  const shotB = await page.locator('#live').screenshot();
  assert.ok(!shotA.equals(shotB), 'the live image did not change in 0.4 s');
  const fps = (await waitState((s) => s.camera.fps >= 15, 'camera ≥ 15 frames/s', 15000)).camera.fps;
  step(`live image updates (${fps.toFixed(1)} frames/s encoded)`);

  // ---- drive with keys: insert with ↑ while held, stop on release ----------------------------------------
  await page.locator('body').click({ position: { x: 5, y: 300 } });
  await page.keyboard.down('ArrowUp');
  await waitState((s) => s.velocity.moving, 'motion while ↑ is held', 5000);
  await sleep(1500);
  // Moving within the last 50 ms (ten control periods): `moving` alone is false at a tick that had no new
  // joint state (the arm holds its set-point for that tick), which a loaded machine makes now and then.
  const held = await state();
  assert.ok(held.velocity.last_moving_time_s >= held.time_s - 0.05,
    `motion stopped while the key was still held (last moving ${held.velocity.last_moving_time_s} s, now ${held.time_s} s)`);
  await page.keyboard.up('ArrowUp');
  const released = await waitState((s) => !s.velocity.moving && s.velocity.qd_norm === 0, 'stop on release', 2000);
  assert.equal(released.state, 'manual');
  step(`↑ held 1.5 s: inserted to ${(released.ground_truth.insertion_m * 1000).toFixed(1)} mm, stopped on release`);

  // ---- capture two views -----------------------------------------------------------------------------------
  await page.click('#capture');
  await page.locator('.thumb').first().waitFor({ timeout: 15000 });
  await page.keyboard.down('d');
  await sleep(900);
  await page.keyboard.up('d');
  await page.keyboard.down('w');
  await sleep(500);
  await page.keyboard.up('w');
  await waitState((s) => !s.velocity.moving, 'stop after d/w', 2000);
  await page.click('#capture');
  await page.locator('.thumb').nth(1).waitFor({ timeout: 15000 });
  const graph = (await api('/api/graph')).data;
  assert.equal(graph.views.length, 2);
  assert.ok(graph.edges.length >= 1, 'the two views are not linked');
  await page.locator('#graph .vertex').nth(1).waitFor();
  step(`captured 2 views, edges ${JSON.stringify(graph.edges)}`);

  // ---- execute back to the first; the state reaches converged --------------------------------------------
  await page.click('.thumb[data-id="0"]');
  await page.click('#execute');
  await waitState((s) => s.state === 'servoing', 'servoing', 5000);
  await page.locator('#graph circle.node.target').waitFor({ timeout: 5000 });
  await sleep(1500);
  await page.screenshot({ path: path.join(outDir, 'servoing.png') });
  const converged = await waitState((s) => s.state !== 'servoing', 'the end of the servo', 120000);
  assert.equal(converged.state, 'converged', `servo ended ${converged.state}: ${converged.reason_text}`);
  await page.locator('#state[data-state="converged"]').waitFor({ timeout: 5000 });
  step(`converged to view 0 (final MPD ${converged.final_mpd_px[0].toFixed(2)} px)`);

  // ---- STOP mid-servo: zero velocity ------------------------------------------------------------------------
  await page.click('.thumb[data-id="1"]');
  await page.click('#execute');
  await waitState((s) => s.state === 'servoing' && s.velocity.moving, 'servoing and moving', 10000);
  await sleep(300);
  await page.click('#stop');
  const stopped = await waitState((s) => s.state === 'aborted', 'aborted after STOP', 2000);
  assert.equal(stopped.reason, 'cancelled');
  const still = await waitState((s) => s.velocity.qd_norm === 0 && !s.velocity.moving, 'zero velocity', 1000);
  await page.locator('#state[data-state="aborted"]').waitFor({ timeout: 5000 });
  const reasonText = await page.textContent('#state-reason');
  assert.match(reasonText, /stopped by the operator/);
  step(`STOP mid-servo: ${still.state}, |q̇| = ${still.velocity.qd_norm}, page says "${reasonText.trim()}"`);

  await page.screenshot({ path: path.join(outDir, 'final.png') });
  console.log('gui.browser: PASS');
} catch (e) {
  failed = true;
  console.error('gui.browser: FAIL:', e);
  try {
    const pages = browser ? browser.contexts().flatMap((c) => c.pages()) : [];
    if (pages[0]) await pages[0].screenshot({ path: path.join(outDir, 'failure.png') });
    writeFileSync(path.join(outDir, 'server.log'), serverLog);
    console.error(`screenshot and server log in ${outDir}`);
  } catch { /* best effort */ }
} finally {
  if (browser) await browser.close();
  server.kill('SIGTERM');
  await new Promise((r) => { server.on('exit', r); setTimeout(r, 5000); });
  rmSync(graphDir, { recursive: true, force: true });
}
process.exit(failed ? 1 : 0);
