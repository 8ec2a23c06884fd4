// The dashboard in a real browser: starts `hopper serve` on a free port with a fresh data
// directory, opens the dashboard in Debian's Chromium (headless, through playwright-core),
// starts a small run from the form, sees its progress bar advance and an image appear, and
// saves a screenshot to out/dashboard.png. Exits non-zero on any failure.
//
//   node dashboard.test.mjs [HOPPER_BINARY]     (default ../../build/hopper)
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const hopper = resolve(process.argv[2] || process.env.HOPPER_BINARY || join(here, '../../build/hopper'));
const outDir = join(here, 'out');
const TOTAL_MS = 240_000;

function log(msg) {
  process.stderr.write(`[browser] ${msg}\n`);
}

// Starts the service; resolves with its URL once it prints "open http://...".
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

async function main() {
  const dataDir = mkdtempSync(join(tmpdir(), 'hopper_browser_'));
  const { proc, url: urlPromise } = startService(dataDir);
  let browser = null;
  let failure = null;
  const watchdog = setTimeout(() => {
    log(`gave up after ${TOTAL_MS / 1000} s`);
    proc.kill('SIGKILL');
    process.exit(2);
  }, TOTAL_MS);
  try {
    const url = await urlPromise;
    log(`service at ${url}, data in ${dataDir}`);
    browser = await chromium.launch({
      executablePath: '/usr/bin/chromium',
      args: ['--headless', '--no-sandbox', '--disable-gpu'],
    });
    const page = await browser.newPage({ viewport: { width: 1366, height: 860 } });
    const pageErrors = [];
    page.on('pageerror', (e) => pageErrors.push(e.message));
    page.on('console', (m) => {
      if (m.type() === 'error') log(`console: ${m.text()}`);
    });
    await page.goto(url);
    await page.waitForSelector('#preset option[value="hopper-small"]', { state: 'attached' });

    // The cost estimate is there before anything runs (POST /api/estimate), and follows the
    // form: a scene over the service's limits says why and cannot be started.
    await page.waitForFunction(() => document.getElementById('estimate-summary')
      .textContent.startsWith('Estimate:'), null, { timeout: 20_000 });
    const summary = await page.textContent('#estimate-summary');
    const rows = await page.locator('#estimate-table tr').count();
    if (rows < 5) throw new Error(`the estimate table has ${rows} rows`);
    log(`estimate: ${summary}`);
    await page.fill('#count', '5000000');
    await page.waitForFunction(() => !document.getElementById('estimate-refusal').hidden,
      null, { timeout: 20_000 });
    const refusal = await page.textContent('#estimate-refusal');
    if (!refusal.includes('413') || !refusal.includes('particles.fill.count')) {
      throw new Error(`the refusal does not say why: ${refusal}`);
    }
    if (!(await page.isDisabled('#start'))) throw new Error('a refused scene can be started');
    log(`refusal shown: ${refusal}`);

    // A small run: 200 spheres, a 6-unit discharge.
    await page.fill('#count', '200');
    await page.fill('#discharge', '6');
    await page.waitForFunction(() => document.getElementById('estimate-refusal').hidden &&
      !document.getElementById('start').disabled, null, { timeout: 20_000 });
    const small = await page.textContent('#estimate-summary');
    if (small === summary) throw new Error('the estimate did not follow the form');
    await page.click('#start');
    const run = page.locator('#runs li.run').first();
    await run.waitFor({ timeout: 10_000 });
    const formError = await page.textContent('#form-error');
    if (formError) throw new Error(`the form says: ${formError}`);
    const id = await run.getAttribute('data-id');
    log(`run ${id} started`);

    // The bar advances: two readings, the second larger, while the run goes on.
    const bar = run.locator('.bar');
    const progress = async () => Number(await bar.getAttribute('data-progress'));
    const p0 = await progress();
    const deadline = Date.now() + 90_000;
    let p1 = p0;
    while (Date.now() < deadline && p1 <= p0) {
      await page.waitForTimeout(500);
      p1 = await progress();
    }
    if (!(p1 > p0)) throw new Error(`the progress bar did not move (${p0} -> ${p1})`);
    const width = await run.locator('.bar .fill').evaluate((e) => e.style.width);
    log(`progress ${p0} -> ${p1} (bar width ${width})`);

    // An image appears (rendered on demand from the run's snapshots).
    await page.waitForFunction(() => {
      const img = document.getElementById('image');
      return img && img.complete && img.naturalWidth > 0;
    }, null, { timeout: 120_000, polling: 500 });
    const note = await page.textContent('#image-note');
    log(`image shown: ${note}`);
    const links = await page.locator('#files a').allTextContents();
    if (!links.includes('series.csv') || !links.includes('scene.json')) {
      throw new Error(`file links missing: ${links.join(', ')}`);
    }
    log(`file links: ${links.join(', ')}`);
    if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join('; ')}`);

    mkdirSync(outDir, { recursive: true });
    await page.screenshot({ path: join(outDir, 'dashboard.png'), fullPage: true });
    log(`screenshot: ${join(outDir, 'dashboard.png')}`);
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
