// The dashboard against a service with a token (hopper serve --token): the page asks for the
// token when the service first answers 401 (a wrong answer is asked again), then loads the
// presets and the run list with it; a reload of the tab asks no more (sessionStorage). Exits
// non-zero on any failure.
//
//   node token.test.mjs [HOPPER_BINARY]     (default ../../build/hopper)
import { spawn } from 'node:child_process';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const hopper = resolve(process.argv[2] || process.env.HOPPER_BINARY || join(here, '../../build/hopper'));
const TOKEN = 'browser-test-token-7';

function log(msg) {
  process.stderr.write(`[token] ${msg}\n`);
}

function startService(dataDir) {
  const proc = spawn(hopper, ['serve', '--port', '0', '--data', dataDir, '--threads', '1',
                              '--token', TOKEN], { stdio: ['ignore', 'inherit', 'pipe'] });
  const url = new Promise((ok, fail) => {
    let err = '';
    const timer = setTimeout(() => fail(new Error(`no URL from hopper serve: ${err}`)), 20_000);
    proc.stderr.on('data', (d) => {
      err += d.toString();
      const m = err.match(/open (http:\/\/127\.0\.0\.1:\d+\/)/);
      if (m) {
        clearTimeout(timer);
        ok(m[1]);
      }
    });
    proc.on('exit', (code) => fail(new Error(`hopper serve exited (${code}): ${err}`)));
  });
  return { proc, url };
}

async function main() {
  const dataDir = mkdtempSync(join(tmpdir(), 'hopper_token_'));
  const { proc, url: urlPromise } = startService(dataDir);
  let browser = null;
  let failure = null;
  const watchdog = setTimeout(() => {
    log('gave up after 120 s');
    proc.kill('SIGKILL');
    process.exit(2);
  }, 120_000);
  try {
    const url = await urlPromise;
    // Without the token the API refuses, with a JSON error.
    const refused = await fetch(`${url}api/runs`);
    if (refused.status !== 401) throw new Error(`GET /api/runs without the token: ${refused.status}`);
    const body = await refused.json();
    if (!body.error || !body.error.includes('token')) throw new Error(`401 body: ${JSON.stringify(body)}`);

    browser = await chromium.launch({
      executablePath: '/usr/bin/chromium',
      args: ['--headless', '--no-sandbox', '--disable-gpu'],
    });
    const page = await browser.newPage();
    const pageErrors = [];
    page.on("pageerror", (e) => pageErrors.push(e.message));
    const asked = [];
    page.on('dialog', async (d) => {
      asked.push(d.message());
      // First a wrong token, then the right one.
      await d.accept(asked.length === 1 ? 'not-the-token' : TOKEN);
    });
    await page.goto(url);
    await page.waitForSelector('#preset option[value="hopper-small"]', { state: 'attached', timeout: 30_000 });
    log(`asked ${asked.length} times: ${JSON.stringify(asked[0] || '')}`);
    if (asked.length !== 2) throw new Error(`the token was asked ${asked.length} times, expected 2 (a wrong answer, then the token)`);
    const stored = await page.evaluate(() => sessionStorage.getItem('hopper-token'));
    if (stored !== TOKEN) throw new Error(`sessionStorage holds ${stored}`);

    // A run started from the form goes through with the token.
    await page.fill('#count', '100');
    await page.fill('#discharge', '2');
    await page.click('#start');
    await page.locator('#runs li.run').first().waitFor({ timeout: 30_000 });
    const formError = await page.textContent('#form-error');
    if (formError) throw new Error(`the form says: ${formError}`);

    await page.reload();
    await page.waitForSelector('#preset option[value="hopper-small"]', { state: 'attached', timeout: 30_000 });
    if (asked.length !== 2) throw new Error(`asked again after a reload (${asked.length} times)`);
    if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join('; ')}`);
    log('ok: asked once (after one wrong answer), kept for the session, runs started with it');
  } catch (e) {
    failure = e;
  } finally {
    clearTimeout(watchdog);
    if (browser) await browser.close();
    proc.kill('SIGTERM');
    await new Promise((ok) => proc.on('exit', ok));
    rmSync(dataDir, { recursive: true, force: true });
  }
  if (failure) {
    log(`FAILED: ${failure.message}`);
    process.exit(1);
  }
}

main();
