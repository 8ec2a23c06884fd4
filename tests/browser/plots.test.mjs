// The dashboard's plots in a real browser (Debian's Chromium, headless, through playwright-core):
// `hopper serve` on a free port with a fresh data directory and two runs of hopper-small made
// small (1,200 and 300 spheres, frames every 2 time units). For the running one: the discharge,
// forces and throughput plots exist, have data and follow it (their point counts grow); the
// field images play as a movie; a click on a density image gives a probe plot; once both have
// run, the comparison plot shows two runs. Saves out/dashboard-running.png (while the first
// runs, after the probe) and out/dashboard-plots.png (at the end). Exits non-zero on any
// failure.
//
//   node plots.test.mjs [HOPPER_BINARY]     (default ../../build/hopper)
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const hopper = resolve(process.argv[2] || process.env.HOPPER_BINARY || join(here, '../../build/hopper'));
const outDir = join(here, 'out');
const TOTAL_MS = 360_000;

function log(msg) {
  process.stderr.write(`[plots] ${msg}\n`);
}

function startService(dataDir) {
  const proc = spawn(hopper, ['serve', '--port', '0', '--data', dataDir, '--threads', '1'], {
    stdio: ['ignore', 'inherit', 'pipe'],
  });
  const url = new Promise((ok, fail) => {
    let err = '';
    const timer = setTimeout(() => fail(new Error(`no URL from hopper serve: ${err}`)), 20_000);
    proc.stderr.on('data', (d) => {
      err += d.toString();
      process.stderr.write(d);
      const m = err.match(/open (http:\/\/127\.0\.0\.1:\d+\/)/);
      if (m) {
        clearTimeout(timer);
        ok(m[1]);
      }
    });
    proc.on('error', (e) => fail(new Error(`cannot start ${hopper}: ${e.message}`)));
    proc.on('exit', (code) => fail(new Error(`hopper serve exited (${code}): ${err}`)));
  });
  return { proc, url };
}

function stopService(proc) {
  return new Promise((ok) => {
    if (proc.exitCode !== null || proc.pid === undefined) return ok(proc.exitCode);
    proc.on('exit', (code) => ok(code));
    proc.kill('SIGTERM');
    setTimeout(() => proc.kill('SIGKILL'), 15_000).unref();
  });
}

// hopper-small with `count` spheres, its orifice, the discharge at most `discharge` time units,
// and cheap frames every 2 (density, velocity, stress on a grid of spacing 1).
function runBody(count, orifice, discharge) {
  return {
    preset: 'hopper-small',
    set: {
      'particles.fill.count': count,
      'hopper.orifice_diameter': orifice,
      'stages.2.max_duration': discharge,
      'output.snapshot_interval': 5,
      'averaging.times': [],
      'averaging.every': 2,
      'averaging.temporal_width': 0,
      'averaging.azimuthal_samples': 4,
      'averaging.grid.spacing': 1,
      'averaging.fields': ['density', 'velocity', 'stress'],
      'render.times': [],
      'render.width': 480,
      'render.height': 360,
    },
  };
}

async function post(url, body) {
  const res = await fetch(url, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify(body),
  });
  const j = await res.json();
  if (res.status !== 201) throw new Error(`POST ${url}: ${res.status} ${JSON.stringify(j)}`);
  return j.id;
}

async function state(base, id) {
  const res = await fetch(`${base}api/runs/${id}`);
  return (await res.json()).state;
}

const points = (page, plot) =>
  page.$eval(`#${plot}`, (e) => Number(e.dataset.points || 0));

async function until(what, f, ms, every = 300) {
  const end = Date.now() + ms;
  for (;;) {
    const v = await f();
    if (v) return v;
    if (Date.now() > end) throw new Error(`timed out waiting for ${what}`);
    await new Promise((ok) => setTimeout(ok, every));
  }
}

async function main() {
  const dataDir = mkdtempSync(join(tmpdir(), 'hopper_plots_'));
  const { proc, url: urlPromise } = startService(dataDir);
  let browser = null;
  let failure = null;
  const watchdog = setTimeout(() => {
    log(`gave up after ${TOTAL_MS / 1000} s`);
    proc.kill('SIGKILL');
    process.exit(2);
  }, TOTAL_MS);
  try {
    const base = await urlPromise;
    log(`service at ${base}, data in ${dataDir}`);
    // A runs first (one run at a time); B waits in the queue.
    // A: 60 % of 1,200 leave within the 100 time units (Beverloo: about 10 per time unit).
    const a = await post(`${base}api/runs`, runBody(1200, 4, 100));
    const b = await post(`${base}api/runs`, runBody(300, 5, 30));
    log(`runs ${a} (1,200 spheres) and ${b} (300, queued)`);

    browser = await chromium.launch({
      executablePath: '/usr/bin/chromium',
      args: ['--headless', '--no-sandbox', '--disable-gpu'],
    });
    const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
    const pageErrors = [];
    page.on('pageerror', (e) => pageErrors.push(e.message));
    page.on('console', (m) => {
      if (m.type() === 'error') log(`console: ${m.text()}`);
    });
    await page.goto(base);
    if (!(await page.evaluate(() => Plots.available))) throw new Error('uPlot did not load');
    await page.click(`#runs li[data-id="${a}"]`);
    if (await page.isHidden('#plots')) throw new Error('the plots card is hidden');

    // Each plot of the running run gets data, then more while it runs.
    await until(`run ${a} running`, async () => (await state(base, a)) === 'running', 60_000);
    const plots = ['plot-discharge', 'plot-forces', 'plot-speed'];
    const first = {};
    for (const p of plots) {
      first[p] = await until(`${p} to have data`, async () => points(page, p), 60_000);
    }
    for (const p of plots) {
      const grown = await until(`${p} to follow the run`, async () => {
        const n = await points(page, p);
        return n > first[p] ? n : 0;
      }, 60_000);
      log(`${p}: ${first[p]} -> ${grown} points while ${a} runs`);
    }
    const legend = await page.textContent('#plot-discharge .u-legend');
    for (const s of ['in the hopper', 'fit 10-60 %', 'Beverloo']) {
      if (!legend.includes(s)) throw new Error(`the discharge plot lacks "${s}": ${legend}`);
    }
    const forces = await page.textContent('#plot-forces .u-legend');
    for (const s of ['kinetic energy', 'wall force along g', 'weight']) {
      if (!forces.includes(s)) throw new Error(`the forces plot lacks "${s}": ${forces}`);
    }

    // The movie: density frames as they are written, stepped through by Play.
    await page.selectOption('#kind', 'density');
    await until('two density frames', async () =>
      Number(await page.getAttribute('#slider', 'max')) >= 1, 120_000);
    await page.click('#play');
    const seen = new Set();
    await until('the movie to show three times', async () => {
      const note = await page.textContent('#image-note');
      if (note.startsWith('density at discharge time')) seen.add(note);
      return seen.size >= 3;
    }, 90_000, 200);
    log(`movie: ${[...seen].join(' | ')}`);
    await page.click('#play');  // pause

    // The probe: a click on the density image at r = 1, z = 2 (by the image's pixel map).
    await until('a clickable density image', () =>
      page.evaluate(() => imageFrame !== null && document.getElementById('image').complete), 60_000);
    const at = await page.evaluate(() => {
      const img = document.getElementById('image');
      const f = imageFrame;
      const col = f.width / 2 + (1 - f.center_x) / f.world_per_pixel;
      const row = f.height / 2 - (2 - f.center_z) / f.world_per_pixel;
      const box = img.getBoundingClientRect();
      return {
        x: box.left + col * img.clientWidth / img.naturalWidth,
        y: box.top + row * img.clientHeight / img.naturalHeight,
      };
    });
    await page.mouse.click(at.x, at.y);
    const probePoints = await until('the probe plot', async () => points(page, 'plot-probe'), 30_000);
    const probeNote = await page.textContent('#probe-note');
    if (!probeNote.includes('grid point (1, 2)')) throw new Error(`probe: ${probeNote}`);
    log(`probe: ${probePoints} frames; ${probeNote}`);
    if (await page.isHidden('#probe-marker')) throw new Error('no marker at the probed point');
    // The dashboard while the run goes on: its plots, the movie's frame and the probe.
    mkdirSync(outDir, { recursive: true });
    const runningNow = await state(base, a);
    await page.screenshot({ path: join(outDir, 'dashboard-running.png'), fullPage: true });
    log(`screenshot while ${a} is ${runningNow}: ${join(outDir, 'dashboard-running.png')}`);

    // Both runs to their end; then both on the comparison plot.
    await until(`run ${a} to finish`, async () => (await state(base, a)) === 'finished', 200_000, 1000);
    await until(`run ${b} to finish`, async () => (await state(base, b)) === 'finished', 200_000, 1000);
    const fitted = await until('the fit in the legend', async () => {
      const l = await page.textContent('#plot-discharge .u-legend');
      return /fit 10-60 %: \d/.test(l) ? l : null;
    }, 30_000);
    log(`discharge legend: ${fitted.replace(/\s+/g, ' ')}`);
    for (const id of [a, b]) {
      await page.check(`#runs li[data-id="${id}"] .compare-box`);
    }
    await until('two runs on the comparison plot', () =>
      page.$eval('#plot-compare', (e) => Number(e.dataset.runs || 0) === 2 &&
                                           Number(e.dataset.points || 0) > 10), 30_000);
    const compareLegend = await page.textContent('#plot-compare .u-legend');
    for (const id of [a, b]) {
      if (!compareLegend.includes(id)) throw new Error(`run ${id} not compared: ${compareLegend}`);
    }
    log(`comparison: ${await points(page, 'plot-compare')} points of 2 runs`);
    if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join('; ')}`);

    await page.waitForTimeout(500);
    mkdirSync(outDir, { recursive: true });
    await page.screenshot({ path: join(outDir, 'dashboard-plots.png'), fullPage: true });
    log(`screenshot: ${join(outDir, 'dashboard-plots.png')}`);
  } catch (e) {
    failure = e;
  } finally {
    if (browser) await browser.close().catch(() => {});
    const code = await stopService(proc);
    clearTimeout(watchdog);
    if (code !== 0 && !failure) failure = new Error(`hopper serve exited with ${code} on SIGTERM`);
    rmSync(dataDir, { recursive: true, force: true });
  }
  if (failure) {
    log(`FAILED: ${failure.message}`);
    process.exit(1);
  }
  log('passed');
}

main();
