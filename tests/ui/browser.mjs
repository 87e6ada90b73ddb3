// The operator page in a real browser: Debian's chromium, headless, driven by playwright-core
// (from control/ui/node_modules; no browser download). Each case starts binpick itself on a free
// loopback port and checks the page against what binpick wrote.
//
//   node tests/ui/browser.mjs CASE --binpick PATH --out DIR [--scenes DIR]
//     live    a short twin clearing: the scan and detections shown, the counters against
//             report.json at the end, screenshots during and at the end
//     kuka    a 3-pellet clearing through the KUKA twin: the arm from the driver's pose stream,
//             the counters against report.json
//     control pause (the arm holds still), resume, stop (the arm holds still, the report says
//             who stopped it)
//     token   bound to 127.0.0.2: every request and the socket refused without the token; the
//             idle page with it, and its dry run
//     screens ci/ui-screens: a 60-pellet clearing's screenshots, first paint, the 3D view's frame
//             rate, and the clearing's wall time with the page open against without
// Exit code 0 when every check held; each failed check is printed.
import { spawn } from 'node:child_process';
import { createRequire } from 'node:module';
import { mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const require = createRequire(join(here, '../../control/ui/package.json'));
const { chromium } = require('playwright-core');

const args = process.argv.slice(2);
const testCase = args[0];
const opt = (name, fallback) => {
  const i = args.indexOf(`--${name}`);
  return i >= 0 ? args[i + 1] : fallback;
};
const binpick = resolve(opt('binpick', join(here, '../../build/control/binpick')));
const out = resolve(opt('out', join(here, '../../out/ui')));
const scenes = resolve(opt('scenes', join(here, '../../scenes')));
const browserPath = process.env.BINPICK_CHROMIUM ?? '/usr/bin/chromium';
mkdirSync(out, { recursive: true });

let failures = 0;
function check(ok, what, detail = '') {
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}${detail ? `: ${detail}` : ''}`);
  if (!ok) ++failures;
  return ok;
}

// binpick with the page; resolves once it printed the page's address.
function startBinpick(argv, label) {
  const proc = spawn(binpick, argv, { stdio: ['ignore', 'pipe', 'pipe'] });
  let stderr = '';
  let stdout = '';
  const exited = new Promise((done) => proc.on('exit', (code, signal) => done({ code, signal })));
  proc.stdout.on('data', (d) => { stdout += d; });
  const url = new Promise((found, failed) => {
    proc.stderr.on('data', (d) => {
      stderr += d;
      const m = /ui: the operator's page at (\S+)/.exec(stderr);
      if (m) found(m[1]);
    });
    exited.then(({ code }) => failed(new Error(`${label}: binpick ended (exit ${code}) before serving:\n${stderr}`)));
  });
  return { proc, url, exited, log: () => stderr, stdout: () => stdout };
}

async function launch() {
  return chromium.launch({
    executablePath: browserPath,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      '--enable-unsafe-swiftshader', '--use-angle=swiftshader'],
  });
}

async function openPage(browser, url) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 850 } });
  page.on('pageerror', (e) => check(false, 'no script error on the page', e.message));
  const response = await page.goto(url);
  return { page, response };
}

const waitBody = (page, attr, predicate, timeout) =>
  page.waitForFunction(([a, p]) => new Function('v', `return ${p}`)(document.body.dataset[a]), [attr, predicate], { timeout, polling: 200 });

const counter = (page, key) => page.$eval(`#counters [data-key="${key}"]`, (e) => e.textContent);

async function stopBinpick(run) {
  run.proc.kill('SIGINT');
  const timer = setTimeout(() => run.proc.kill('SIGKILL'), 20000);
  const r = await run.exited;
  clearTimeout(timer);
  return r;
}

// ---- live: a short clearing, watched ----------------------------------------------------------

async function live() {
  const report = join(out, 'live-run');
  rmSync(report, { recursive: true, force: true });
  const run = startBinpick(['clear', '--pellets', '8', '--layers', '1', '--seed', '11', '--report',
    report, '--ui', '127.0.0.1:0', '--ui-stay'], 'live');
  const url = await run.url;
  const browser = await launch();
  try {
    const { page, response } = await openPage(browser, url);
    check(response.status() === 200, 'the page is served', `HTTP ${response.status()}`);
    await waitBody(page, 'scanPoints', 'Number(v) > 1000', 180000);
    await waitBody(page, 'detections', 'Number(v) > 0', 60000);
    const shown = await page.evaluate(() => ({ points: window.binpick.scanPoints, detections: window.binpick.detections }));
    check(shown.points > 1000, 'the scan is drawn', `${shown.points} points`);
    check(shown.detections >= 6, 'the detections are drawn', `${shown.detections} of 8 pellets`);
    await page.screenshot({ path: join(out, 'live-clearing.png') });
    await waitBody(page, 'report', 'v === "shown"', 300000);
    await page.waitForTimeout(500);
    await page.screenshot({ path: join(out, 'live-end.png') });
    const rep = JSON.parse(readFileSync(join(report, 'report.json'), 'utf8'));
    const pairs = [['placed', rep.pellets_placed_by_controller], ['attempts', rep.attempts],
      ['picks', rep.picks], ['scans', rep.scans], ['pellets_left', rep.pellets_left]];
    for (const [key, want] of pairs) {
      const got = await counter(page, key);
      check(got === String(want), `the page's ${key} is report.json's`, `${got} against ${want}`);
    }
    const cycle = await counter(page, 'cycle_s_mean');
    check(Math.abs(Number(cycle) - rep.cycle_time_s_mean) < 0.006, "the page's cycle time is report.json's",
      `${cycle} against ${rep.cycle_time_s_mean.toFixed(3)}`);
    const collector = await page.$eval('#end-table [data-key="pellets in the collector"]', (e) => e.textContent);
    check(collector === `${rep.pellets_in_collector} of ${rep.pellets_initial}`, 'the end shows the collector',
      collector);
    check(await page.$eval('body', (b) => b.dataset.state) === 'Cleared', 'the state says cleared');
    const pictures = await page.$$eval('#end-pictures img', (imgs) => imgs.map((i) => ({ src: i.getAttribute('alt'), w: i.naturalWidth })));
    check(pictures.length >= 3 && pictures.every((p) => p.w > 0), "the run's pictures are shown",
      pictures.map((p) => `${p.src} ${p.w} px`).join(', '));
    const log = await page.$eval('#log', (e) => e.textContent);
    check(/pick 1: the/.test(log) && /scan 1:/.test(log), 'the log shows the picks and scans');
  } finally {
    await browser.close();
  }
  const { code } = await stopBinpick(run);
  check(code === 0, 'binpick cleared the boat and ended on Ctrl-C', `exit code ${code}`);
}

// ---- kuka: the same page through the KUKA twin (the driver, the KRL program, RSI) --------------

async function kuka() {
  const report = join(out, 'kuka-run');
  rmSync(report, { recursive: true, force: true });
  const run = startBinpick(['clear', '--robot', 'kuka-twin', '--pellets', '3', '--layers', '1', '--seed', '4',
    '--report', report, '--ui', '127.0.0.1:0', '--ui-stay'], 'kuka');
  const url = await run.url;
  const browser = await launch();
  try {
    const { page } = await openPage(browser, url);
    await waitBody(page, 'mode', 'v === "kuka-twin"', 20000);
    check(/KUKA twin/.test(await page.$eval('#mode', (e) => e.textContent)), 'the page says the KUKA twin');
    await waitBody(page, 'report', 'v === "shown"', 600000);
    const rep = JSON.parse(readFileSync(join(report, 'report.json'), 'utf8'));
    for (const [key, want] of [['placed', rep.pellets_placed_by_controller], ['attempts', rep.attempts], ['scans', rep.scans]]) {
      const got = await counter(page, key);
      check(got === String(want), `the page's ${key} is report.json's`, `${got} against ${want}`);
    }
    const n = await page.evaluate(() => window.binpick.robotUpdates);
    check(n > 20, "the arm followed the KUKA driver's pose stream", `${n} pose updates`);
    check(rep.success === true, 'the boat was cleared through the KRL program', rep.stop_reason);
  } finally {
    await browser.close();
  }
  const { code } = await stopBinpick(run);
  check(code === 0, 'binpick ended on Ctrl-C', `exit code ${code}`);
}

// ---- control: pause, resume, stop ---------------------------------------------------------------

async function joints(page) {
  return page.evaluate(() => ({ q: window.binpick.topics.robot?.joints_deg, n: window.binpick.robotUpdates }));
}

const same = (a, b) => a && b && a.length === b.length && a.every((v, i) => Math.abs(v - b[i]) < 1e-9);

async function control() {
  const report = join(out, 'control-run');
  rmSync(report, { recursive: true, force: true });
  const run = startBinpick(['clear', '--pellets', '20', '--layers', '2', '--seed', '12', '--report',
    report, '--ui', '127.0.0.1:0', '--ui-stay'], 'control');
  const url = await run.url;
  const browser = await launch();
  try {
    const { page } = await openPage(browser, url);
    await page.waitForFunction(() => Number(document.querySelector('#counters [data-key="placed"]').textContent) >= 1, null, { timeout: 240000, polling: 200 });
    await page.click('#btn-pause');
    await waitBody(page, 'paused', 'v === "true"', 120000);
    const placedAtPause = await counter(page, 'placed');
    const a = await joints(page);
    await page.waitForTimeout(2500);
    const b = await joints(page);
    // The pose stream goes on (once a second when the arm stands) and shows it still.
    check(b.n > a.n && same(a.q, b.q), 'paused, the arm holds still',
      `${b.n - a.n} poses, ${JSON.stringify(a.q)} then ${JSON.stringify(b.q)}`);
    check(await counter(page, 'placed') === placedAtPause, 'paused, nothing is placed');
    check(/Paused/.test(await page.$eval('#banner', (e) => e.textContent)), 'the page says paused');
    await page.screenshot({ path: join(out, 'control-paused.png') });
    await page.click('#btn-resume');
    await waitBody(page, 'paused', 'v === "false"', 30000);
    await page.waitForFunction((n) => Number(document.querySelector('#counters [data-key="placed"]').textContent) > n,
      Number(placedAtPause), { timeout: 120000, polling: 200 });
    const placedAfter = await counter(page, 'placed');
    check(Number(placedAfter) > Number(placedAtPause), 'resumed, the next pellet is placed', `${placedAtPause} then ${placedAfter}`);
    await page.click('#btn-stop');
    await waitBody(page, 'finished', 'v === "true"', 120000);
    await page.waitForTimeout(1000);  // the last poses out
    const c = await joints(page);
    await page.waitForTimeout(2500);
    const d = await joints(page);
    // (It may stop where it paused: both are the camera home pose between two pellets.)
    check(c.n > b.n, 'the arm moved between the resume and the stop', `${b.n} then ${c.n} pose updates`);
    check(d.n > c.n && c.q && same(c.q, d.q), 'stopped, the arm holds still',
      `${d.n - c.n} poses, ${JSON.stringify(c.q)} then ${JSON.stringify(d.q)}`);
    const banner = await page.$eval('#banner', (e) => e.textContent);
    check(/Stopped: stopped on request/.test(banner), 'the page says why it stopped', banner);
    await page.screenshot({ path: join(out, 'control-stopped.png') });
  } finally {
    await browser.close();
  }
  const { code } = await stopBinpick(run);
  check(code === 1, 'a stopped run is not cleared', `exit code ${code}`);
  const rep = JSON.parse(readFileSync(join(report, 'report.json'), 'utf8'));
  check(/^stopped on request.* from the web page at 127\.0\.0\.1:\d+$/.test(rep.stop_reason),
    "report.json's stop reason names the page", rep.stop_reason);
  check(/^the web page at 127\.0\.0\.1:\d+$/.test(rep.stop_requested_by), 'report.json says who stopped it', rep.stop_requested_by);
  check(rep.pauses === 1, 'report.json counts the pause', String(rep.pauses));
  const log = rep.log.join('\n');
  check(/pause requested from the web page at 127\.0\.0\.1:\d+: after the current pick/.test(log), 'the log has the pause and who asked');
  check(/resumed from the web page/.test(log) && /stop requested from the web page/.test(log), 'the log has the resume and the stop');
  check(rep.pellets_lost === 0 && rep.collisions === 0, 'nothing lost, nothing hit', `${rep.pellets_lost} lost, ${rep.collisions} collisions`);
}

// ---- token: another address needs it ------------------------------------------------------------

async function token() {
  const run = startBinpick(['ui', '--config', join(scenes, 'cell.yaml'), '--report', join(out, 'no-such-report'),
    '--ui', '127.0.0.2:0', '--robot-wait-s', '0.5'], 'token');
  const url = new URL(await run.url);
  const secret = url.searchParams.get('token');
  check(/^[0-9a-f]{32}$/.test(secret ?? ''), 'a token was generated and printed', secret);
  const base = `http://${url.host}`;
  for (const path of ['/', '/app.js', '/api/snapshot', '/?token=0123456789abcdef0123456789abcdef']) {
    const r = await fetch(base + path);
    check(r.status === 401, `without the token ${path} is refused`, `HTTP ${r.status}`);
  }
  const posted = await fetch(`${base}/api/control/dry-run`, { method: 'POST', headers: { 'X-Binpick-Control': '1' } });
  check(posted.status === 401, 'without the token a control is refused', `HTTP ${posted.status}`);
  check((await fetch(`${base}/api/snapshot?token=${secret}`)).status === 200, 'with the token the snapshot is served');
  const browser = await launch();
  try {
    const bare = await browser.newPage();
    const refused = await bare.goto(`${base}/`);
    check(refused.status() === 401, 'the page without the token is refused', `HTTP ${refused.status()}`);
    const opened = await bare.evaluate((u) => new Promise((done) => {
      const ws = new WebSocket(u);
      ws.onopen = () => done('open');
      ws.onerror = () => done('refused');
      setTimeout(() => done('timeout'), 5000);
    }), `ws://${url.host}/ws`);
    check(opened === 'refused', 'the socket without the token is refused', opened);
    const { page, response } = await openPage(browser, url.href);
    check(response.status() === 200, 'the page with the token is served');
    await waitBody(page, 'connected', 'v === "true"', 20000);
    await waitBody(page, 'mode', 'v === "idle"', 20000);
    check(await page.isVisible('#btn-dry-run'), 'the idle page has the dry run');
    await page.click('#btn-dry-run');
    await waitBody(page, 'dryRuns', 'v === "1"', 20000);
    await waitBody(page, 'dryRunning', 'v === "false"', 60000);
    const text = await page.$eval('#dry-run-output', (e) => e.textContent);
    check(/dry run 1:/.test(text), 'the dry run ran and the page shows it', text.split('\n')[0]);
    const log = await page.$eval('#log', (e) => e.textContent);
    check(/dry run requested from the web page at 127\.0\.0\./.test(log), 'the log says who asked for the dry run');
    await page.screenshot({ path: join(out, 'idle.png') });
  } finally {
    await browser.close();
  }
  const { code } = await stopBinpick(run);
  check(code === 0, 'binpick ui ends on Ctrl-C', `exit code ${code}`);
  check(/without the token refused from/.test(run.log() + run.stdout()), 'the refusals are logged');
}

// ---- screens: ci/ui-screens' pictures and figures -----------------------------------------------

function clearingWithoutBrowser(pellets, seed, dir, extra) {
  rmSync(dir, { recursive: true, force: true });
  const proc = spawn(binpick, ['clear', '--pellets', pellets, '--layers', '3', '--seed', seed, '--report', dir, ...extra],
    { stdio: ['ignore', 'ignore', 'ignore'] });
  return new Promise((done) => proc.on('exit', () => done(JSON.parse(readFileSync(join(dir, 'report.json'), 'utf8')))));
}

async function clearingWatched(pellets, seed, dir, figures, pictures) {
  rmSync(dir, { recursive: true, force: true });
  const run = startBinpick(['clear', '--pellets', pellets, '--layers', '3', '--seed', seed, '--report', dir,
    '--ui', '127.0.0.1:0', '--ui-stay'], 'screens');
  const url = await run.url;
  const browser = await launch();
  try {
    const { page } = await openPage(browser, url);
    const paint = await page.evaluate(() => {
      const nav = performance.getEntriesByType('navigation')[0];
      const fcp = performance.getEntriesByName('first-contentful-paint')[0];
      return { first_contentful_paint_ms: fcp?.startTime, dom_content_loaded_ms: nav?.domContentLoadedEventEnd };
    });
    (figures.first_contentful_paint_ms ??= []).push(paint.first_contentful_paint_ms);
    (figures.dom_content_loaded_ms ??= []).push(paint.dom_content_loaded_ms);
    await waitBody(page, 'detections', 'Number(v) > 0', 300000);
    await page.waitForFunction(() => Number(document.querySelector('#counters [data-key="placed"]').textContent) >= 5, null, { timeout: 300000, polling: 500 });
    figures.scan_points_shown = await page.evaluate(() => window.binpick.scanPoints);
    figures.detections_shown = await page.evaluate(() => window.binpick.detections);
    (figures.fps_while_clearing ??= []).push(await page.evaluate(() => window.binpick.fps(4000)));
    if (pictures) await page.screenshot({ path: join(out, 'clearing.png') });
    await waitBody(page, 'report', 'v === "shown"', 900000);
    // The 3D view with the last 60-pellet scan's detections, the cell idle: its frame rate.
    await page.click('#end-close');
    (figures.fps_idle ??= []).push(await page.evaluate(() => window.binpick.fps(5000)));
    if (pictures) {
      await page.screenshot({ path: join(out, 'clearing-3d.png') });
      await page.evaluate(() => { document.getElementById('end').hidden = false; });
      await page.screenshot({ path: join(out, 'end.png') });
    }
  } finally {
    await browser.close();
  }
  await stopBinpick(run);
  return JSON.parse(readFileSync(join(dir, 'report.json'), 'utf8'));
}

const median = (v) => {
  const s = [...v].sort((x, y) => x - y);
  return s.length % 2 ? s[(s.length - 1) / 2] : (s[s.length / 2 - 1] + s[s.length / 2]) / 2;
};

async function screens() {
  const pellets = opt('pellets', '60');
  const seed = opt('seed', '21');
  const repeats = Number(opt('repeats', '1'));
  const figures = { pellets: Number(pellets), seed: Number(seed), repeats };
  // The same clearing three ways, in turn: without the page; with the page served and no browser
  // on it; with the page open in Chromium (on the same 2 cores: the browser's own drawing counts).
  const wall = { without_page: [], page_served_no_browser: [], page_open: [] };
  const sim = new Set();
  const attempts = new Set();
  for (let i = 0; i < repeats; ++i) {
    const a = await clearingWithoutBrowser(pellets, seed, join(out, 'screens-plain'), []);
    const b = await clearingWithoutBrowser(pellets, seed, join(out, 'screens-served'), ['--ui', '127.0.0.1:0']);
    const c = await clearingWatched(pellets, seed, join(out, 'screens-run'), figures, i === repeats - 1);
    for (const [k, r] of [['without_page', a], ['page_served_no_browser', b], ['page_open', c]]) {
      wall[k].push(r.wall_time_s);
      sim.add(r.sim_time_s.toFixed(3));
      attempts.add(`${r.attempts}/${r.scans}/${r.success}`);
    }
    console.log(`repeat ${i + 1}: ${a.wall_time_s.toFixed(1)} s without the page, ${b.wall_time_s.toFixed(1)} s served, ${c.wall_time_s.toFixed(1)} s open`);
  }
  figures.wall_s = wall;
  figures.wall_s_median = Object.fromEntries(Object.entries(wall).map(([k, v]) => [k, median(v)]));
  figures.ratio_served_over_without = figures.wall_s_median.page_served_no_browser / figures.wall_s_median.without_page;
  figures.ratio_open_over_without = figures.wall_s_median.page_open / figures.wall_s_median.without_page;
  for (const k of ['first_contentful_paint_ms', 'dom_content_loaded_ms', 'fps_while_clearing', 'fps_idle'])
    figures[`${k}_median`] = median(figures[k]);
  figures.sim_s = [...sim];
  writeFileSync(join(out, 'ui_figures.json'), `${JSON.stringify(figures, null, 2)}\n`);
  console.log(JSON.stringify(figures, null, 2));
  check(sim.size === 1 && attempts.size === 1, 'the page changes nothing of the clearing (same simulated time, attempts, scans)',
    `${[...sim].join(', ')} s; ${[...attempts].join(', ')}`);
}

const cases = { live, kuka, control, token, screens };
if (!cases[testCase]) {
  console.error(`usage: browser.mjs ${Object.keys(cases).join('|')} --binpick PATH --out DIR`);
  process.exit(2);
}
try {
  await cases[testCase]();
} catch (e) {
  check(false, `${testCase} ran to its end`, e.stack ?? String(e));
}
console.log(failures ? `${testCase}: ${failures} check(s) failed` : `${testCase}: every check held`);
process.exit(failures ? 1 : 0);
