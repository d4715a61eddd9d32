// The dashboard in a real browser against a real garage: headless Chromium
// (Debian's, /usr/bin/chromium) driven by playwright-core. It enters a token,
// submits a park job through the form, sees the robots move on the map and
// the job reach done in the job list, opens the job's page and sees its
// force and estimation-error plots drawn. Screenshots go to
// $ICART_ARTIFACT_DIR (the build dir's Testing/artifacts under ctest).
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { test, after } from 'node:test';
import { chromium } from 'playwright-core';
import { startGarage, stopGarage, stopAll } from './garage.mjs';

const CHROMIUM = process.env.ICART_CHROMIUM || '/usr/bin/chromium';
const ARTIFACTS = process.env.ICART_ARTIFACT_DIR || path.join(os.tmpdir(), 'icart-artifacts');
fs.mkdirSync(ARTIFACTS, { recursive: true });

let browser = null;
after(async () => {
  if (browser) await browser.close().catch(() => {});
  stopAll();
});

const log = (...a) => console.log(`[${new Date().toISOString().slice(11, 19)}]`, ...a);

test('park a car through the dashboard and watch it happen', { timeout: 600000 }, async () => {
  assert.ok(fs.existsSync(CHROMIUM), `${CHROMIUM} is missing (apt-get install chromium)`);
  const t0 = Date.now();
  const g = await startGarage();
  log(`garage up: http=${g.http} robots=${g.robotIds.join(',')}`);
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'icart-chromium-'));
  // A fresh profile (--user-data-dir): playwright passes it for a persistent context.
  browser = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    viewport: { width: 1600, height: 1000 },
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = browser.pages()[0] || (await browser.newPage());
  const consoleErrors = [];
  page.on('console', (m) => {
    if (m.type() === 'error') consoleErrors.push(m.text());
  });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  const base = `http://127.0.0.1:${g.http}/`;
  await page.goto(base);
  await page.waitForSelector('#stream-status[data-state="off"]');

  // The token, entered in the page and kept in localStorage.
  await page.fill('#token-input', g.token);
  await page.click('#token-save');
  await page.waitForSelector('#stream-status[data-state="live"]', { timeout: 15000 });
  assert.equal(await page.evaluate(() => localStorage.getItem('icart.token')), g.token);
  // The map: slots from the server, one marker per robot once they report.
  await page.waitForFunction(() => document.querySelectorAll('#map g.slot').length > 0);
  const slots = await page.$$eval('#map g.slot', (e) => e.length);
  assert.ok(slots >= 10, `${slots} slots drawn`);
  await page.waitForFunction((ids) => ids.every((id) => document.querySelector(`#map g.robot[data-id="${id}"][data-status="idle"]`)),
    g.robotIds, { timeout: 20000 });
  const before = await page.$$eval('#map g.robot', (es) => es.map((e) => ({ id: e.dataset.id, x: +e.dataset.x, y: +e.dataset.y })));
  log('robots at', JSON.stringify(before));

  // A park job through the form.
  await page.selectOption('#job-kind', 'park');
  await page.fill('#job-plate', 'WEB-001');
  await page.fill('#job-length', '5.0');
  await page.fill('#job-width', '1.9');
  await page.fill('#job-mass', '1800');
  await page.selectOption('#job-bay', 'IN1');
  await page.click('#job-submit');
  await page.waitForSelector('#job-result.ok[data-job-id]', { timeout: 10000 });
  const jobId = Number(await page.getAttribute('#job-result', 'data-job-id'));
  log(`job ${jobId} accepted`);
  await page.waitForSelector(`#jobs tr[data-job-id="${jobId}"]`);

  // The robots move on the map (from the event stream).
  await page.waitForFunction((b) => {
    const now = [...document.querySelectorAll('#map g.robot')];
    return now.some((e) => {
      const o = b.find((r) => r.id === e.dataset.id);
      return o && Math.hypot(+e.dataset.x - o.x, +e.dataset.y - o.y) > 0.5;
    });
  }, before, { timeout: 120000, polling: 200 });
  const moved = await page.$$eval('#map g.robot', (es) => es.map((e) => ({ id: e.dataset.id, x: +e.dataset.x, y: +e.dataset.y })));
  log('robots moved to', JSON.stringify(moved));
  // Mid-job: a planned path on the map and the carried car.
  await page.waitForFunction((id) => {
    const tr = document.querySelector(`#jobs tr[data-job-id="${id}"]`);
    return tr && ['transporting', 'lowering', 'returning', 'done', 'failed', 'cancelled'].includes(tr.dataset.state);
  }, jobId, { timeout: 300000, polling: 250 });
  const midState = await page.getAttribute(`#jobs tr[data-job-id="${jobId}"]`, 'data-state');
  const paths = await page.$$eval('#map polyline.planned', (e) => e.length);
  log(`job ${jobId} ${midState}; ${paths} planned paths drawn`);
  await page.screenshot({ path: path.join(ARTIFACTS, 'dashboard-transport.png') });

  // The job finishes: done in the job list.
  await page.waitForFunction((id) => {
    const tr = document.querySelector(`#jobs tr[data-job-id="${id}"]`);
    return tr && ['done', 'failed', 'cancelled'].includes(tr.dataset.state);
  }, jobId, { timeout: 400000, polling: 250 });
  const end = await page.$eval(`#jobs tr[data-job-id="${jobId}"] td.state`, (e) => `${e.textContent} ${e.title || ''}`);
  assert.equal(end.trim(), 'done', `job ended ${end}`);
  await page.waitForFunction(() => document.querySelector('#map g.slot.occupied') !== null, null, { timeout: 10000 });
  await page.screenshot({ path: path.join(ARTIFACTS, 'dashboard.png') });
  log(`job ${jobId} done after ${((Date.now() - t0) / 1000).toFixed(1)} s`);

  // Its page: non-empty force plots of both robots and the estimation error.
  await page.click(`#jobs tr[data-job-id="${jobId}"] a`);
  await page.waitForSelector('#view-job:not([hidden])');
  await page.waitForSelector('#job-state.done');
  const facts = await page.$eval('#job-facts', (e) => e.textContent);
  assert.ok(facts.includes('1800 kg'), `the job's facts show its car's mass: ${facts}`);
  await page.waitForFunction(() => ['#plot-leader', '#plot-follower', '#plot-error']
    .every((s) => Number(document.querySelector(s).dataset.points || 0) > 10), null, { timeout: 15000 });
  const counts = await page.$$eval('svg.plot', (es) => es.map((e) => [e.id, Number(e.dataset.points), Number(e.dataset.series)]));
  log('plots', JSON.stringify(counts));
  for (const [id, n, series] of counts) {
    assert.ok(n > 10, `${id}: ${n} points`);
    assert.equal(series, 3, `${id}: ${series} series`);
  }
  const polylines = await page.$$eval('svg.plot polyline.series', (es) => es.map((e) => e.getAttribute('points').split(' ').length));
  assert.ok(polylines.every((n) => n > 5), `polylines ${polylines}`);
  await page.screenshot({ path: path.join(ARTIFACTS, 'dashboard-job.png'), fullPage: true });
  assert.deepEqual(consoleErrors, [], 'no errors in the page');
  const report = await stopGarage(g);
  log('simulator end report', JSON.stringify(report));
  assert.ok(report, 'the garage stopped in order');
  log(`screenshots in ${ARTIFACTS}; total ${((Date.now() - t0) / 1000).toFixed(1)} s`);
});
