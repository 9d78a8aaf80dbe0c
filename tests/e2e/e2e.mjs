// End-to-end test of the built page (dist/) in Debian's Chromium, driven
// like a person: the example is shown, runs are uploaded through the file
// input, the JSON download is compared with the command-line tool's, a bad
// file shows its error beside a good one, markup in a file name stays text,
// no request leaves the origin, the console stays clean; the figures'
// legends, ticks and zoom, the verdicts on the cards, the comparison of five
// runs, the layout at 390, 1366 and 1920 px and axe-core's checks. Screenshots
// (390, 1366 and 1920 px, and deviceScaleFactor 2) go to tests/e2e/out/.
//
// Run: node tests/e2e/e2e.mjs   (after scripts/build.sh and cargo build --release)
import { chromium } from 'playwright-core';
import { createServer } from 'node:http';
import { readFile, readdir, mkdir, writeFile, mkdtemp, truncate } from 'node:fs/promises';
import { execFileSync } from 'node:child_process';
import { tmpdir } from 'node:os';
import { createHash } from 'node:crypto';
import path from 'node:path';
import assert from 'node:assert/strict';

const root = path.resolve(path.dirname(new URL(import.meta.url).pathname), '../..');
const dist = path.join(root, 'dist');
const out = path.join(root, 'tests/e2e/out');
const cli = path.join(root, 'target/release/rlg-sfc');
await mkdir(out, { recursive: true });

const types = { '.html': 'text/html', '.js': 'text/javascript', '.css': 'text/css', '.wasm': 'application/wasm', '.json': 'application/json' };
const server = createServer(async (req, res) => {
  const url = new URL(req.url, 'http://x');
  const file = path.join(dist, decodeURIComponent(url.pathname === '/' ? '/index.html' : url.pathname));
  if (!file.startsWith(dist)) { res.writeHead(403).end(); return; }
  try {
    const body = await readFile(file);
    res.writeHead(200, { 'content-type': types[path.extname(file)] ?? 'application/octet-stream' }).end(body);
  } catch {
    res.writeHead(404).end('not found');
  }
});
await new Promise((r) => server.listen(0, '127.0.0.1', r));
const origin = `http://127.0.0.1:${server.address().port}`;

// Inputs, and the CLI's report on them (run from their folder so names match).
const work = await mkdtemp(path.join(tmpdir(), 'rlg-sfc-e2e-'));
execFileSync(cli, ['simulate', '--revolutions', '20000', '--seed', '11', '-o', path.join(work, 'run-20k.csv')]);
await writeFile(path.join(work, 'bad.csv'), 'period_s,count\n1.48,2779000\n1.48,27x9000\n1.48,2779001\n');
const cliJson = JSON.parse(execFileSync(cli, ['analyze', '--json', 'run-20k.csv'], { cwd: work }).toString());
const sha256 = async (file) => createHash('sha256').update(await readFile(file)).digest('hex');
const run20kSha = await sha256(path.join(work, 'run-20k.csv'));
const run20kSize = (await readFile(path.join(work, 'run-20k.csv'))).length;
const rfc3339 = /^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$/;
// A run whose b2 term is not supported (the verdicts' cards), and four more
// short runs for the comparison; axe-core's script for the checks.
execFileSync(cli, ['simulate', '--revolutions', '8000', '--seed', '5', '-o', path.join(work, 'warn.csv')]);
const warnSha = await sha256(path.join(work, 'warn.csv'));
const fiveMore = ['r1.csv', 'r2.csv', 'r3.csv', 'r4.csv'];
for (const [k, f] of fiveMore.entries()) execFileSync(cli, ['simulate', '--revolutions', '6000', '--seed', String(21 + k), '-o', path.join(work, f)]);
const axeSource = await readFile(path.join(root, 'node_modules/axe-core/axe.min.js'), 'utf8');

// The iTXt/tEXt entries and the size of a PNG file.
function pngInfo(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const info = { width: view.getUint32(16), height: view.getUint32(20), text: {} };
  for (let at = 8; at < bytes.length;) {
    const length = view.getUint32(at);
    const type = bytes.subarray(at + 4, at + 8).toString('latin1');
    const data = bytes.subarray(at + 8, at + 8 + length);
    if (type === 'iTXt' || type === 'tEXt') {
      const zero = data.indexOf(0);
      const keyword = data.subarray(0, zero).toString('latin1');
      let rest = data.subarray(zero + 1);
      if (type === 'iTXt') {
        rest = rest.subarray(2);
        rest = rest.subarray(rest.indexOf(0) + 1);
        rest = rest.subarray(rest.indexOf(0) + 1);
      }
      info.text[keyword] = rest.toString('utf8');
    }
    at += 12 + length;
  }
  return info;
}

const chromeArgs = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage'];
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: chromeArgs });

const failures = [];
function check(name, fn) {
  try { fn(); console.log(`ok   ${name}`); } catch (e) { failures.push(name); console.log(`FAIL ${name}\n     ${e.message.split('\n').join('\n     ')}`); }
}

function closeEnough(a, b, where = '', relative = 1e-6) {
  if (typeof a === 'number' && typeof b === 'number') {
    // wasm's exp() and glibc's differ in the last bit; ill-conditioned
    // coefficients (a 3-term fit with a long time constant) amplify that to
    // ~1e-7 relative, well inside what the data determine.
    const tol = relative * Math.max(1e-300, Math.abs(a), Math.abs(b));
    assert.ok(Math.abs(a - b) <= tol, `${where}: ${a} vs ${b}`);
  } else if (Array.isArray(a)) {
    assert.equal(a.length, b.length, `${where}: length`);
    a.forEach((v, i) => closeEnough(v, b[i], `${where}[${i}]`, relative));
  } else if (a && typeof a === 'object') {
    assert.deepEqual(Object.keys(a).sort(), Object.keys(b).sort(), `${where}: keys`);
    for (const k of Object.keys(a)) closeEnough(a[k], b[k], `${where}.${k}`, relative);
  } else {
    assert.equal(a, b, where);
  }
}

async function session(deviceScaleFactor) {
  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 }, deviceScaleFactor, acceptDownloads: true });
  const page = await context.newPage();
  const requests = [];
  const consoleErrors = [];
  const dialogs = [];
  page.on('request', (r) => requests.push(r.url()));
  page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') consoleErrors.push(m.text() + ' @' + JSON.stringify(m.location())); });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  page.on('dialog', (d) => { dialogs.push(d.message()); d.dismiss(); });
  // #test-hooks: the page exposes a way to make its engine fail (checked below).
  await page.goto(origin + '/#test-hooks');
  await page.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
  return { context, page, requests, consoleErrors, dialogs };
}

try {
  // ---- HiDPI look -----------------------------------------------------------
  {
    const { context, page } = await session(2);
    // Once the worker has drawn the figures ("ready" comes first: taken
    // then, the screenshot caught canvases mid-draw and looked mis-scaled).
    // The first draw may come before layout has given the canvases their
    // size (the resize observer then redraws them): wait for the steady
    // state, and fail below if it never comes.
    await page
      .waitForFunction(() => {
        const c = document.querySelector('#fig-theta4');
        const w = Number(c?.dataset.backing?.split('x')[0]);
        return w > 0 && Math.abs(w - 2 * c.getBoundingClientRect().width) <= 2;
      }, null, { timeout: 10_000 })
      .catch(() => {});
    const backing = await page.$eval('#fig-theta4', (c) => [Number(c.dataset.backing.split('x')[0]), c.getBoundingClientRect().width]);
    check('HiDPI: canvas backing store is 2× its CSS width', () => assert.ok(Math.abs(backing[0] - 2 * backing[1]) <= 2, String(backing)));
    await page.screenshot({ path: path.join(out, 'page-hidpi.png'), fullPage: true, caret: 'initial' });
    await context.close();
  }

  // ---- the first screen: name, the strip of terms, Θ(t) with fit and residual ----
  // At 1366 × 768 (DSF 1 and 2), for the example (a thermal run, seven terms)
  // and a plain run (six): all of it above the fold, each term on one line.
  // At 1920 the strip takes the width of the results column.
  {
    const firstScreen = () => page0.evaluate(() => {
      const box = (e) => { const r = e.getBoundingClientRect(); return { top: r.top, bottom: r.bottom, left: r.left, right: r.right, height: r.height }; };
      const terms = [...document.querySelectorAll('#terms .term')].map((t) => ({
        text: t.textContent, ...box(t),
        oneLine: Math.abs(box(t.querySelector('.sym')).top - box(t.querySelector('.mark')).top) <= 6 && t.scrollWidth <= t.clientWidth,
        hasPm: Boolean(t.querySelector('.pm')), verdict: t.dataset.verdict, mark: t.querySelector('.mark').textContent,
      }));
      const theta = document.getElementById('fig-theta4');
      return {
        name: box(document.getElementById('run-name')), terms, strip: box(document.getElementById('terms')), main: box(document.querySelector('.main')),
        theta: box(theta.closest('figure')), thetaPanels: JSON.parse(theta.dataset.layout ?? '{"panels":[]}').panels.length,
        height: window.innerHeight, scroll: document.documentElement.scrollWidth - window.innerWidth,
      };
    });
    let page0;
    const expectFirstScreen = (s, where, count) => check(`the first screen at ${where}: the run's name, ${count} terms on one line each, and Θ(t) with its fit and residual`, () => {
      assert.equal(s.terms.length, count, JSON.stringify(s.terms));
      assert.ok(s.terms.every((t) => t.oneLine), JSON.stringify(s.terms));
      assert.ok(s.terms.every((t) => t.verdict === 'ok' ? t.mark === '✓' : t.mark.length > 1), JSON.stringify(s.terms));
      assert.ok(s.terms.filter((t) => !/τ_T/.test(t.text)).every((t) => t.hasPm && /±/.test(t.text)), JSON.stringify(s.terms));
      assert.ok(s.name.top >= 0 && s.name.bottom <= s.height, JSON.stringify(s.name));
      assert.ok(s.theta.top >= 0 && s.theta.bottom <= s.height, `Θ(t) figure at ${JSON.stringify(s.theta)} in a ${s.height} px window`);
      assert.ok(s.thetaPanels >= 2, 'Θ(t) without its residual panel');
      assert.equal(s.scroll, 0);
    });
    const ready = async (p) => {
      await p.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
      await p.waitForFunction(() => document.getElementById('fig-theta4')?.dataset.layout && document.querySelectorAll('#terms .term').length > 0, null, { timeout: 20_000 });
      await p.waitForTimeout(300);
    };
    for (const dsf of [1, 2]) {
      const ctx = await browser.newContext({ viewport: { width: 1366, height: 768 }, deviceScaleFactor: dsf });
      page0 = await ctx.newPage();
      await page0.goto(origin + '/');
      await ready(page0);
      expectFirstScreen(await firstScreen(), `1366 × 768, DSF ${dsf}, the example (thermal)`, 7);
      if (dsf === 1) await page0.screenshot({ path: path.join(out, 'first-screen-1366-thermal.png'), caret: 'initial' });
      await page0.setInputFiles('#file-input', [path.join(work, 'run-20k.csv')]);
      await page0.waitForFunction(() => document.getElementById('run-name').textContent === 'run-20k.csv' && document.body.dataset.state === 'ready', null, { timeout: 30_000 });
      await ready(page0);
      expectFirstScreen(await firstScreen(), `1366 × 768, DSF ${dsf}, a plain run`, 6);
      if (dsf === 1) await page0.screenshot({ path: path.join(out, 'first-screen-1366-plain.png'), caret: 'initial' });
      await ctx.close();
    }
    const ctx = await browser.newContext({ viewport: { width: 1920, height: 1080 } });
    page0 = await ctx.newPage();
    await page0.goto(origin + '/');
    await ready(page0);
    const wide = await firstScreen();
    expectFirstScreen(wide, '1920 × 1080, the example', 7);
    check('at 1920 px the strip of terms uses the width: six terms a row, across the results column', () => {
      const firstRow = wide.terms.filter((t) => Math.abs(t.top - wide.terms[0].top) < 2);
      assert.ok(firstRow.length >= 6, JSON.stringify(wide.terms));
      assert.ok(Math.max(...firstRow.map((t) => t.right)) >= wide.main.right - 8, JSON.stringify({ firstRow, main: wide.main }));
    });
    await page0.screenshot({ path: path.join(out, 'first-screen-1920.png'), caret: 'initial' });
    await ctx.close();
  }

  const { context, page, requests, consoleErrors, dialogs } = await session(1);

  // ---- the example ----------------------------------------------------------
  const exampleName = await page.textContent('#run-name');
  const badgeVisible = await page.isVisible('#example-badge');
  const cards = await page.$$eval('#cards .card', (cs) => cs.map((c) => c.textContent));
  check('opens with the example analysed and labelled', () => {
    assert.match(exampleName, /example/);
    assert.ok(badgeVisible);
    // The six of Eq. 10 and τ_T (the example has a temperature column).
    assert.equal(cards.length, 7);
    assert.ok(cards.some((c) => /thermal delay/.test(c)));
  });
  // The example's temperature: its figure, τ_T beside 1/α, the Earth-rate line.
  const exampleThermal = await page.evaluate(() => ({
    figureShown: !document.getElementById('fig-temperature').closest('figure').hidden,
    backing: document.getElementById('fig-temperature').dataset.backing,
    verdicts: [...document.querySelectorAll('#verdicts li')].map((li) => li.textContent),
    rows: [...document.querySelectorAll('#numbers tbody tr')].map((tr) => tr.textContent),
  }));
  check('the example shows its temperature figure, τ_T beside 1/α and the Earth-rate line', () => {
    assert.ok(exampleThermal.figureShown);
    assert.ok(exampleThermal.backing && !exampleThermal.backing.startsWith('0x'), exampleThermal.backing);
    assert.ok(cards.some((c) => /thermal time constant τ_T/.test(c) && /τ_T\/\(1\/α\)/.test(c)), JSON.stringify(cards));
    assert.ok(exampleThermal.verdicts.some((v) => /^Earth rate: Ω_e = Ω_E·sin φ = 7\.100 deg\/h/.test(v)), JSON.stringify(exampleThermal.verdicts));
    assert.ok(exampleThermal.verdicts.some((v) => /^Temperature \(temp_c\): τ_T = .* beside 1\/α = /.test(v)), JSON.stringify(exampleThermal.verdicts));
    assert.ok(exampleThermal.rows.some((r) => /thermal time constant τ_T/.test(r)));
  });
  const [temperaturePng] = await Promise.all([page.waitForEvent('download'), page.click('#fig-temperature ~ * button.png, figure:has(#fig-temperature) button.png')]);
  const temperaturePngInfo = pngInfo(await readFile(await temperaturePng.path()));
  check('the example\'s temperature figure exports as PNG', () => {
    assert.deepEqual([temperaturePngInfo.width, temperaturePngInfo.height], [1600, 1000]);
    assert.ok(/Temperature/.test(temperaturePngInfo.text.Title), JSON.stringify(temperaturePngInfo.text));
  });
  await page.screenshot({ path: path.join(out, 'page.png'), fullPage: true, caret: 'initial' });

  // ---- upload a good and a bad file -----------------------------------------
  const started = Date.now();
  await page.setInputFiles('#file-input', [path.join(work, 'run-20k.csv'), path.join(work, 'bad.csv')]);
  await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li').length === 2, null, { timeout: 60_000 });
  const wallMs = Date.now() - started;
  const pageMs = Number(await page.getAttribute('body', 'data-last-ms'));
  console.log(`info 20 000-revolution run + bad file: ${pageMs} ms in the page (${wallMs} ms wall, drop to all figures drawn)`);
  const items = await page.$$eval('#run-list li', (lis) => lis.map((li) => ({ ok: li.dataset.ok, text: li.textContent })));
  check('bad file shows its error (file, line, expected) beside the good run', () => {
    const bad = items.find((i) => i.ok === 'false');
    const good = items.find((i) => i.ok === 'true');
    assert.ok(good && /run-20k\.csv/.test(good.text), JSON.stringify(items));
    assert.ok(bad, JSON.stringify(items));
    assert.match(bad.text, /bad\.csv, line 3, column "count": found "27x9000"; expected a finite number/);
  });
  const selectedName = await page.textContent('#run-name');
  const temperatureHidden = await page.evaluate(() => document.getElementById('fig-temperature').closest('figure').hidden);
  check('the uploaded run is selected and the example is gone', () => {
    assert.match(selectedName, /run-20k\.csv/);
    assert.ok(temperatureHidden, 'a run without temperature has no temperature figure');
    assert.ok(!items.some((i) => /example/.test(i.text)), JSON.stringify(items));
  });

  // ---- plan the next run -------------------------------------------------------
  // The panel, opened, a target typed: the recommended duration is the CLI's
  // (`rlg-sfc plan --from`, the same run), the figure drawn with a panel per
  // term; a target that cannot be used is reported at its field.
  const cliPlan = JSON.parse(execFileSync(cli, ['plan', '--json', '--from', 'run-20k.csv', '--target', 'dsfc1_ppm_per_h=0.002'], { cwd: work }).toString());
  await page.click('#plan-box summary');
  await page.fill('#plan-dsfc1_ppm_per_h', '0.002');
  await page.click('#plan-form button[type="submit"]');
  await page.waitForFunction(() => /Recommended|No run/.test(document.getElementById('plan-result').textContent), null, { timeout: 30_000 });
  await page.waitForFunction(() => JSON.parse(document.getElementById('plan-canvas').dataset.layout ?? '{"panels":[]}').panels.length >= 3, null, { timeout: 30_000 });
  const planShown = await page.evaluate(() => ({
    text: document.getElementById('plan-result').textContent,
    hours: Number(document.body.dataset.planH),
    layout: JSON.parse(document.getElementById('plan-canvas').dataset.layout),
    label: document.getElementById('plan-canvas').getAttribute('aria-label'),
  }));
  check('the plan panel gives the CLI\'s recommended duration and draws σ against duration', () => {
    assert.ok(cliPlan.recommended.duration_h > 0, JSON.stringify(cliPlan.recommended));
    closeEnough(planShown.hours, cliPlan.recommended.duration_h, 'recommended duration (h)', 2e-3);
    assert.match(planShown.text, /Recommended: a run of [\d.]+ h, limited by ΔSFC1\./);
    assert.match(planShown.text, /This run: [\d.]+ h\./);
    assert.ok(planShown.layout.panels.length >= 3, JSON.stringify(planShown.layout.panels.length));
    for (const p of planShown.layout.panels) assert.ok(new Set(p.x_ticks).size === p.x_ticks.length && new Set(p.y_ticks).size === p.y_ticks.length, JSON.stringify(p));
    assert.match(planShown.label, /against the run's duration/);
  });
  await page.$eval('#plan-box', (el) => el.scrollIntoView());
  // The worker's canvas shows what it drew once the worker is idle (it is
  // still making the new run's downloads): the screenshot is for looking at.
  await page.waitForTimeout(1500);
  await page.locator('#plan-box').screenshot({ path: path.join(out, 'plan-panel.png') });
  await page.fill('#plan-dsfc1_ppm_per_h', '-1');
  await page.click('#plan-form button[type="submit"]');
  await page.waitForFunction(() => document.getElementById('plan-error').textContent !== '', null, { timeout: 30_000 });
  const planProblem = await page.evaluate(() => ({
    error: document.getElementById('plan-error').textContent,
    invalid: document.getElementById('plan-dsfc1_ppm_per_h').getAttribute('aria-invalid'),
  }));
  check('a target that cannot be used is reported at its field', () => {
    assert.match(planProblem.error, /'-1' for dsfc1_ppm_per_h: a standard deviation above 0 in ppm\/h/);
    assert.equal(planProblem.invalid, 'true');
  });
  await page.fill('#plan-dsfc1_ppm_per_h', '');
  await page.click('#plan-box summary');

  // ---- download-json equals the CLI's JSON ------------------------------------
  // The record's optional fields reach every export.
  await page.fill('#gyro-serial', 'RLG-0042 ☆');
  await page.fill('#operator', 'A. <Tester>');
  await page.waitForTimeout(400);
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#download-json')]);
  const pageJson = JSON.parse(await readFile(await download.path(), 'utf8'));
  check('a report download is named from the serial, the run and the date', () => assert.match(download.suggestedFilename(), /^RLG-0042_run-20k_\d{4}-\d{2}-\d{2}-report\.json$/));
  check('download-json gives the CLI\'s JSON for the uploaded run', () => {
    assert.equal(pageJson.runs.length, 1);
    // `iterations` is a diagnostic: wasm's and glibc's exp() differ in the last
    // bit, which can change the count by one without moving the result.
    const strip = (r) => ({ ...r, fit4: { ...r.fit4, iterations: 0 }, fit3: { ...r.fit3, iterations: 0 }, ml: r.ml && { ...r.ml, fit: { ...r.ml.fit, full_passes: 0, coarse_passes: 0 } } });
    closeEnough(strip(pageJson.runs[0]), strip(cliJson.runs[0]), 'runs[0]');
    closeEnough(pageJson.summary.alpha_per_s, cliJson.summary.alpha_per_s, 'summary.alpha_per_s');
    assert.equal(pageJson.errors.length, 1);
    assert.equal(pageJson.errors[0].file, 'bad.csv');
    assert.equal(pageJson.errors[0].line, 3);
  });
  check('the JSON download carries the provenance: version, date, settings, serial, operator, each file\'s SHA-256 as the CLI\'s', () => {
    const p = pageJson.provenance;
    const c = cliJson.provenance;
    assert.equal(p.software, 'rlg-sfc');
    assert.equal(p.version, c.version);
    assert.match(p.created_utc, rfc3339);
    assert.ok(Math.abs(Date.parse(p.created_utc) - Date.now()) < 3600e3, p.created_utc);
    assert.deepEqual(p.settings, c.settings);
    assert.equal(p.gyro_serial, 'RLG-0042 ☆');
    assert.equal(p.operator, 'A. <Tester>');
    const run = p.inputs.find((i) => i.name === 'run-20k.csv');
    assert.deepEqual(run, c.inputs[0]);
    assert.equal(run.sha256, run20kSha);
    assert.equal(run.size_bytes, run20kSize);
    assert.ok(p.inputs.some((i) => i.name === 'bad.csv' && i.sha256.length === 64), JSON.stringify(p.inputs));
  });

  // ---- a figure as PNG: print size, title, run name, provenance ---------------
  const [pngDownload] = await Promise.all([page.waitForEvent('download'), page.click('#figures figure:nth-child(2) button.png')]);
  const pngBytes = await readFile(await pngDownload.path());
  await writeFile(path.join(out, 'export-figure.png'), pngBytes);
  const png = pngInfo(pngBytes);
  const secondTitle = await page.textContent('#figures figure:nth-child(2) figcaption span');
  check('a PNG export is 1600 × 1000 px with the figure\'s title, the run\'s name and the provenance', () => {
    assert.deepEqual([png.width, png.height], [1600, 1000]);
    assert.ok(png.text.Title.includes(secondTitle) && png.text.Title.includes('run-20k.csv'), JSON.stringify(png.text));
    assert.equal(png.text.Software, `rlg-sfc ${cliJson.provenance.version}`);
    assert.match(png.text['Creation Time'], rfc3339);
    assert.ok(png.text.Source.includes(run20kSha), png.text.Source);
    assert.match(png.text.Comment, /RLG-0042 ☆/);
    assert.equal(png.text.Author, 'A. <Tester>');
  });
  const shown = await page.$$eval('#numbers tbody tr', (rows) => Object.fromEntries(rows.map((r) => [r.cells[0].textContent + ' ' + r.cells[2].textContent, r.cells[1].textContent])));
  // "All numbers" opened: no number or unit broken across lines.
  await page.click('#table-box summary');
  const brokenCells = await page.$$eval('#numbers tbody tr', (rows) => {
    const lines = (e) => { const r = document.createRange(); r.selectNodeContents(e); return new Set([...r.getClientRects()].map((b) => Math.round(b.top))).size; };
    return rows.flatMap((r) => [r.cells[1], r.cells[2]].filter((c) => c.textContent && lines(c) > 1).map((c) => c.textContent));
  });
  await page.click('#table-box summary');
  check('"All numbers" keeps every value and unit on one line (K_n and pulse/arcsec whole)', () => assert.deepEqual(brokenCells, []));
  check('the page table shows the CLI numbers', () => {
    const alpha = Number(shown['α 1/s']);
    assert.ok(Math.abs(alpha / cliJson.runs[0].alpha_per_s - 1) < 1e-3, `${alpha} vs ${cliJson.runs[0].alpha_per_s}`);
    assert.equal(shown['revolutions '], String(cliJson.runs[0].revolutions));
  });

  // ---- K_n and θ re-analyse ---------------------------------------------------
  await page.fill('#theta-deg', '2');
  await page.waitForFunction(() => /θ = 2°/.test(document.getElementById('status').textContent), null, { timeout: 20_000 });
  const dtheta2 = await page.$eval('#numbers tbody', (b) => [...b.rows].find((r) => /installation-angle drift/.test(r.cells[0].textContent)).cells[1].textContent);
  check('changing θ re-analyses: dθ halves for θ = 2°', () => {
    const ratio = Number(dtheta2) / cliJson.runs[0].dtheta_arcsec_per_h;
    assert.ok(Math.abs(ratio - Math.sin(Math.PI / 180) / Math.sin(2 * Math.PI / 180)) < 0.01, `ratio ${ratio}`);
  });

  // The estimator switch: the maximum-likelihood estimate fills the numbers
  // and the JSON download, the paper's is kept beside it; and back.
  await page.selectOption('#estimator', 'ml');
  await page.waitForFunction(() => /maximum-likelihood estimate/.test(document.getElementById('status').textContent), null, { timeout: 20_000 });
  const [mlDownload] = await Promise.all([page.waitForEvent('download'), page.click('#download-json')]);
  const mlJson = JSON.parse(await readFile(await mlDownload.path(), 'utf8'));
  const mlCard = await page.$eval('#cards .card', (c) => c.textContent);
  check('the estimator switch reaches the numbers, the cards and the JSON download', () => {
    assert.equal(pageJson.runs[0].estimator, 'paper');
    assert.equal(mlJson.runs[0].estimator, 'ml');
    closeEnough(mlJson.runs[0].alpha_per_s, pageJson.runs[0].ml.alpha_per_s, 'ML α on top');
    closeEnough(mlJson.runs[0].paper.alpha_per_s, pageJson.runs[0].alpha_per_s, 'paper α kept');
    assert.match(mlCard, /paper: /);
  });
  await page.selectOption('#estimator', 'paper');
  await page.waitForFunction(() => /paper's estimate/.test(document.getElementById('status').textContent), null, { timeout: 20_000 });

  // A K_n that is not a number: the engine's one check answers at the field,
  // the runs keep their numbers, and a valid K_n clears the message.
  await page.fill('#kn', 'abc');
  await page.waitForFunction(() => /K_n/.test(document.getElementById('param-error').textContent), null, { timeout: 20_000 });
  const knError = await page.evaluate(() => [document.getElementById('param-error').textContent, document.getElementById('kn').getAttribute('aria-invalid'), document.getElementById('theta-deg').getAttribute('aria-invalid')]);
  check('an unusable K_n is reported at its field by the engine\'s check', () => {
    assert.match(knError[0], /K_n = NaN cannot be used; expected a positive scale factor/);
    assert.deepEqual(knError.slice(1), ['true', 'false']);
  });
  await page.fill('#kn', '');
  await page.waitForFunction(() => document.getElementById('param-error').textContent === '' && /Re-analysed/.test(document.getElementById('status').textContent), null, { timeout: 20_000 });

  // The latitude field: refused at 95°, an Earth-rate line at the paper's site.
  await page.fill('#latitude-deg', '95');
  await page.waitForFunction(() => /latitude/.test(document.getElementById('param-error').textContent), null, { timeout: 20_000 });
  const latitudeError = await page.evaluate(() => [document.getElementById('param-error').textContent, document.getElementById('latitude-deg').getAttribute('aria-invalid')]);
  await page.fill('#latitude-deg', '28.1669');
  await page.waitForFunction(() => [...document.querySelectorAll('#verdicts li')].some((li) => li.textContent.startsWith('Earth rate')), null, { timeout: 20_000 });
  const earthLine = await page.evaluate(() => [...document.querySelectorAll('#verdicts li')].find((li) => li.textContent.startsWith('Earth rate')).textContent);
  check('the latitude field is checked and gives the Earth-rate line', () => {
    assert.match(latitudeError[0], /latitude = 95° cannot be used/);
    assert.equal(latitudeError[1], 'true');
    assert.match(earthLine, /Ω_e = Ω_E·sin φ = 7\.100 deg\/h/);
  });
  await page.fill('#latitude-deg', '');
  await page.waitForFunction(() => ![...document.querySelectorAll('#verdicts li')].some((li) => li.textContent.startsWith('Earth rate')), null, { timeout: 20_000 });

  // ---- save the model, apply it ------------------------------------------------
  // Downloads start within the click: ten quick clicks, ten files.
  const quick = [];
  const onDownload = (d) => quick.push(d);
  page.on('download', onDownload);
  // Each download's link is clicked while the button's click is dispatched.
  await page.evaluate(() => {
    globalThis.linkClicks = [];
    let inSave = false;
    window.addEventListener('click', (e) => { if (e.target.id === 'save-model') inSave = true; }, true);
    window.addEventListener('click', (e) => { if (e.target.id === 'save-model') inSave = false; });
    const click = HTMLAnchorElement.prototype.click;
    HTMLAnchorElement.prototype.click = function () { globalThis.linkClicks.push(inSave); return click.call(this); };
  });
  for (let k = 0; k < 10; k++) await page.click('#save-model', { noWaitAfter: true });
  await page.waitForFunction(() => true);
  for (let t = 0; t < 50 && quick.length < 10; t++) await page.waitForTimeout(100);
  page.off('download', onDownload);
  const quickNames = quick.map((d) => d.suggestedFilename());
  const linkClicks = await page.evaluate(() => globalThis.linkClicks);
  const quickModels = await Promise.all(quick.map(async (d) => JSON.parse(await readFile(await d.path(), 'utf8'))));
  check('ten quick clicks on Save model give ten downloads, each a model with its provenance', () => {
    assert.equal(quick.length, 10, JSON.stringify(quickNames));
    assert.deepEqual(linkClicks, Array(10).fill(true), 'each download starts within its click');
    assert.ok(quickNames.every((n) => /^RLG-0042_run-20k_\d{4}-\d{2}-\d{2}-model\.json$/.test(n)), JSON.stringify(quickNames));
    assert.ok(quickModels.every((m) => m.provenance?.source?.sha256 === run20kSha), JSON.stringify(quickModels[0]?.provenance));
  });
  const [modelDownload] = await Promise.all([page.waitForEvent('download'), page.click('#save-model')]);
  const modelPath = path.join(work, 'model.json');
  await writeFile(modelPath, await readFile(await modelDownload.path()));
  const model = JSON.parse(await readFile(modelPath, 'utf8'));
  await page.setInputFiles('#model-input', modelPath);
  await page.waitForSelector('#model-view:not([hidden])', { timeout: 20_000 });
  const modelRows = await page.$$eval('#model-table tbody tr', (rows) => rows.map((r) => [...r.cells].map((c) => c.textContent)));
  check('a saved model downloads and applies to the run', () => {
    assert.equal(model.format, 'rlg-sfc-model/1');
    assert.equal(model.provenance.version, cliJson.provenance.version);
    assert.match(model.provenance.created_utc, rfc3339);
    assert.deepEqual(model.provenance.source, cliJson.provenance.inputs[0]);
    assert.equal(model.provenance.operator, 'A. <Tester>');
    closeEnough(model.terms.alpha_per_s, cliJson.runs[0].alpha_per_s, 'model α');
    const drift = modelRows.find((r) => /drift/.test(r[0]));
    assert.ok(drift && Number(drift[2]) < Number(drift[1]), JSON.stringify(modelRows));
  });

  // ---- markup in a file name stays text ----------------------------------------
  const evil = '<img src=x onerror=alert(1)>.csv';
  // The same markup as an extra column's header: it is reported as an
  // ignored column, in the notes and in the HTML report.
  const evilHeader = '<svg onload=alert(2)>';
  const csv = Buffer.from((await readFile(path.join(work, 'run-20k.csv'), 'utf8'))
    .split('\n')
    .map((l) => (l === '' || l.startsWith('#') ? l : l.startsWith('time_s') ? `${l},${evilHeader}` : `${l},0`))
    .join('\n'));
  await page.setInputFiles('#file-input', [{ name: evil, mimeType: 'text/csv', buffer: csv }]);
  await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li').length === 3, null, { timeout: 60_000 });
  const listText = await page.textContent('#run-list');
  // Select the run with markup in its name and header.
  await page.click(`#run-list li:nth-child(3) button.select`);
  await page.waitForFunction((n) => document.getElementById('run-name').textContent === n, evil, { timeout: 20_000 });
  const notesText = await page.textContent('#notes');
  const injected = await page.$$('#run-list img, #run-name img, #notes svg, #notes img');
  const [htmlDownload] = await Promise.all([page.waitForEvent('download'), page.click('#download-html')]);
  const html = await readFile(await htmlDownload.path(), 'utf8');
  check('a file name and a column header with HTML are shown as text, in the page and in the HTML report', () => {
    assert.ok(listText.includes(evil));
    assert.ok(notesText.includes(evilHeader), notesText);
    assert.equal(injected.length, 0);
    assert.equal(dialogs.length, 0);
    assert.ok(!html.includes('<img src=x'), 'raw markup in the HTML report');
    assert.ok(html.includes('&lt;img src=x onerror=alert(1)&gt;.csv'));
    assert.ok(!html.includes(evilHeader) && html.includes('&lt;svg onload=alert(2)&gt;'), 'header markup escaped in the report');
  });
  await writeFile(path.join(out, 'report.html'), html);
  {
    // The report as opened from disk, at about an A4 page's width.
    const view = await context.newPage();
    await view.setViewportSize({ width: 720, height: 1000 });
    await view.goto('file://' + path.join(out, 'report.html'));
    await view.screenshot({ path: path.join(out, 'report-top.png') });
    const reportLines = await view.evaluate(() => {
      const lines = (e) => { const r = document.createRange(); r.selectNodeContents(e); return new Set([...r.getClientRects()].map((b) => Math.round(b.top))).size; };
      const kn = [...document.querySelectorAll('table.record tr')].find((tr) => tr.cells[0]?.textContent === 'K_n')?.cells[1];
      return { hashes: [...document.querySelectorAll('td.hash')].map(lines), kn: kn ? [kn.textContent, lines(kn)] : null };
    });
    check('the HTML report prints each SHA-256 on one line and its K_n source in words', () => {
      assert.ok(reportLines.hashes.length > 0 && reportLines.hashes.every((n) => n === 1), JSON.stringify(reportLines));
      assert.ok(reportLines.kn && !/<code>/.test(reportLines.kn[0]) && reportLines.kn[1] === 1, JSON.stringify(reportLines));
    });
    await view.$eval('figure', (f) => f.scrollIntoView());
    await view.screenshot({ path: path.join(out, 'report-figure.png') });
    await view.close();
  }
  check('the HTML report is led by the provenance header, failed files after the results', () => {
    const header = html.slice(0, html.indexOf('<svg'));
    for (const field of [`rlg-sfc ${cliJson.provenance.version}`, run20kSha, 'RLG-0042 ☆', 'A. &lt;Tester&gt;', 'created (UTC)', 'installation angle θ', 'estimator']) {
      assert.ok(header.includes(field), `${field} not in the report's header`);
    }
    assert.ok(html.indexOf('Files not analysed') > html.lastIndexOf('<svg'), 'failed files after the figures');
    assert.ok(!/class="err"/.test(html));
  });
  check('the HTML report is self-contained and carries its own CSP (no script)', () => {
    assert.ok(!/(src|href)=["']?(https?:)?\/\//i.test(html), 'external reference in the report');
    assert.ok((html.match(/<svg/g) ?? []).length >= 6);
    assert.match(html, /<meta http-equiv="Content-Security-Policy" content="default-src 'none'/);
    assert.ok(!/<script/i.test(html));
  });

  // A file above the size limit (sparse, nothing to read) is refused before
  // it is read, and stays in the run list with its error.
  const hugePath = path.join(work, 'huge-600MB.csv');
  await writeFile(hugePath, '');
  await truncate(hugePath, 600 * 1024 * 1024);
  await page.setInputFiles('#file-input', [hugePath]);
  await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li').length === 4, null, { timeout: 60_000 });
  const hugeItem = await page.$eval('#run-list li:nth-child(4)', (li) => [li.dataset.ok, li.textContent]);
  const statusAfterHuge = await page.textContent('#status');
  check('a file above the size limit is listed with its refusal, not hidden', () => {
    assert.equal(hugeItem[0], 'false');
    assert.match(hugeItem[1], /huge-600MB\.csv.*the file is 600 MB, more than the 512 MB rlg-sfc reads/s);
    assert.match(statusAfterHuge, /not analysed \(the reason is in the run list\)/);
  });

  // The engine fails (a trap in its wasm module, made on purpose): the page
  // starts a new one, lists the run it was drawing with the failure, and
  // analyses every other file again; later files are analysed as before.
  const shownBeforeCrash = await page.textContent('#run-name');
  await page.evaluate(() => globalThis.rlgSfcTestHooks.crash());
  await page.waitForFunction(() => document.body.dataset.restarts === '1' && document.body.dataset.state === 'ready', null, { timeout: 60_000 });
  await page.waitForFunction(() => document.querySelectorAll('#run-list li').length === 4, null, { timeout: 60_000 });
  const afterCrash = await page.$$eval('#run-list li', (lis) => lis.map((li) => ({ ok: li.dataset.ok, text: li.textContent })));
  check('a failed engine is restarted: the run it failed on is listed with the failure, the others are analysed again', () => {
    const failed = afterCrash.find((i) => i.text.includes(shownBeforeCrash));
    assert.ok(failed && failed.ok === 'false' && /rlg-sfc failed on this file/.test(failed.text), JSON.stringify(afterCrash));
    assert.ok(afterCrash.some((i) => /run-20k\.csv/.test(i.text) && i.ok === 'true'), JSON.stringify(afterCrash));
    assert.ok(afterCrash.some((i) => /bad\.csv/.test(i.text) && i.ok === 'false'), JSON.stringify(afterCrash));
    assert.ok(afterCrash.some((i) => /huge-600MB\.csv/.test(i.text) && i.ok === 'false'), JSON.stringify(afterCrash));
  });
  await page.screenshot({ path: path.join(out, 'page-runs.png'), fullPage: true, caret: 'initial' });

  // ---- privacy and console ----------------------------------------------------
  check('no request leaves the page\'s origin', () => {
    const outside = requests.filter((u) => !u.startsWith(origin + '/') && !u.startsWith('blob:' + origin) && !u.startsWith('data:'));
    assert.deepEqual(outside, []);
  });
  // The one expected message: the panic made on purpose by the restart check.
  const unexpected = consoleErrors.filter((m) => !/crash requested by the test hook|RuntimeError: unreachable/.test(m));
  check('no console errors or warnings', () => assert.deepEqual([...new Set(unexpected)].slice(0, 5), []));
  await context.close();

  // ---- the page as a daily tool: verdicts, figures, zoom, many runs, layout, axe ----
  // Driven at 1366 × 768, then five runs at 390 and 1920 px wide; every
  // state is checked with axe-core and by the figures' layouts (where each
  // panel, its tick labels and the legend were drawn, as the engine reports
  // them to the page for zoom and readout).
  {
    const context = await browser.newContext({ viewport: { width: 1366, height: 768 }, acceptDownloads: true });
    const page = await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') errors.push(m.text()); });
    await page.goto(origin + '/');
    await page.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
    await page.waitForFunction(() => document.querySelectorAll('canvas[data-layout]').length >= 7, null, { timeout: 20_000 });

    const axe = async (where) => {
      await page.evaluate(axeSource);
      const violations = await page.evaluate(async () => (await globalThis.axe.run(document, { resultTypes: ['violations'] })).violations
        .map((v) => `${v.id} (${v.impact}): ${v.nodes.slice(0, 3).map((n) => n.target.join(' ')).join(', ')}`));
      check(`axe-core reports no violations: ${where}`, () => assert.deepEqual(violations, []));
    };
    // Waits for the figures drawn after `act` (the engine's `drawn` message).
    const redrawn = async (act) => {
      const before = Number(await page.getAttribute('body', 'data-drawn'));
      await act();
      await page.waitForFunction((n) => Number(document.body.dataset.drawn) > n && document.body.dataset.state === 'ready', before, { timeout: 60_000 });
      await page.waitForTimeout(150);
    };
    const layouts = () => page.$$eval('canvas[data-layout]', (cs) => cs.filter((c) => c.offsetParent !== null).map((c) => ({ id: c.id, ...JSON.parse(c.dataset.layout) })));
    const overlap = (a, b) => a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3];
    const layoutProblems = (list) => list.flatMap((f) => [
      ...(f.legend ? f.panels.filter((p) => overlap(f.legend, p.rect)).map(() => `${f.id}: the legend overlaps a plotting area`) : []),
      ...f.panels.flatMap((p, k) => [p.x_ticks, p.y_ticks].flatMap((ticks) => {
        const shown = ticks.filter((t) => t !== '');
        return shown.length === new Set(shown).size ? [] : [`${f.id} panel ${k}: duplicate tick labels ${JSON.stringify(shown)}`];
      })),
    ]);
    const checkFigures = async (where) => {
      const list = await layouts();
      check(`legends outside the data and unique tick labels in every figure: ${where}`, () => {
        assert.ok(list.length >= 7, `${list.length} figures`);
        assert.ok(list.filter((f) => f.id.startsWith('fig-') && f.id !== 'fig-allan').every((f) => f.legend), 'a figure without its legend');
        assert.deepEqual(layoutProblems(list), []);
      });
      return list;
    };

    // The example.
    await checkFigures('the example');
    const a11y = await page.evaluate(() => ({
      tabbableCards: document.querySelectorAll('#cards [tabindex]').length,
      alerts: document.querySelectorAll('li[role=alert], [role=alert]').length,
      live: document.querySelectorAll('[aria-live="polite"]').length,
      unlabelledFigures: [...document.querySelectorAll('#figures canvas')].filter((c) => (c.getAttribute('aria-label') ?? '').length < 60).map((c) => c.id),
    }));
    check('cards are not tab stops, errors are not alerts rebuilt on every update, one polite live region, figures have text alternatives', () => {
      assert.deepEqual(a11y, { tabbableCards: 0, alerts: 0, live: 1, unlabelledFigures: [] });
    });
    await axe('the example');
    await page.screenshot({ path: path.join(out, 'page-1366.png'), caret: 'initial' });

    // A run whose terms are not all supported, beside a file that fails.
    await redrawn(() => page.setInputFiles('#file-input', [path.join(work, 'warn.csv'), path.join(work, 'bad.csv')]));
    const cardsNow = await page.$$eval('#cards .card', (cs) => cs.map((c) => ({ label: c.querySelector('.label span').textContent, verdict: c.dataset.verdict, value: c.querySelector('.num').textContent, pm: c.querySelector('.pm')?.textContent ?? '', reason: c.querySelector('.reason')?.textContent ?? '', flag: c.querySelector('.flag')?.textContent ?? '', inside: c.querySelector('.unit').getBoundingClientRect().right <= c.getBoundingClientRect().right })));
    const termsNow = await page.$$eval('#terms .term', (ts) => ts.map((t) => ({ sym: t.querySelector('.sym').textContent, verdict: t.dataset.verdict, mark: t.querySelector('.mark').textContent, title: t.title })));
    const statusWarn = await page.evaluate(() => [document.getElementById('status').textContent, document.getElementById('status').classList.contains('bad')]);
    check('cards show their verdict: the ΔSFC1 and dθ cards of a run that does not support b2 are marked with the reason', () => {
      const by = Object.fromEntries(cardsNow.map((c) => [c.label, c]));
      for (const label of ['ΔSFC1', 'dθ']) {
        assert.equal(by[label].verdict, 'not_supported', JSON.stringify(by[label]));
        assert.equal(by[label].flag, 'not supported');
        assert.match(by[label].reason, /ΔSFC1 term \(b2\) not supported by this run \(\|z\| = [\d.]+ ≤ 1\.96\)/);
      }
      assert.equal(by['ΔSFC0'].verdict, 'ok');
      const strip = Object.fromEntries(termsNow.map((t) => [t.sym, t]));
      for (const sym of ['ΔSFC1', 'dθ']) {
        assert.deepEqual([strip[sym].verdict, strip[sym].mark], ['not_supported', 'not supported'], JSON.stringify(strip[sym]));
        assert.match(strip[sym].title, /not supported: ΔSFC1 term \(b2\) not supported by this run/);
      }
      assert.equal(strip['ΔSFC0'].mark, '✓');
      assert.ok(!cardsNow.some((c) => /b2|b3/.test(c.label)), 'b2/b3 as a card name');
    });
    check('values are rounded to their uncertainty, in one notation', () => {
      for (const c of cardsNow) {
        const sigma = c.pm.replace(/^± /, '').split(' ')[0];
        const decimals = (t) => (t.split('e')[0].split('.')[1] ?? '').length;
        assert.equal(decimals(c.value), decimals(sigma), JSON.stringify(c));
        assert.ok(!/e/.test(c.value + sigma) || (/e/.test(c.value) && /e/.test(sigma)), JSON.stringify(c));
      }
    });
    check('a failed file is shown at the file, not as a red status for the good run', () => {
      assert.equal(statusWarn[1], false, statusWarn[0]);
      assert.match(statusWarn[0], /^1 run analysed; 1 file not analysed/);
    });
    await checkFigures('a run with warnings');
    await axe('a run with warnings and a failed file');

    // Zoom by drag on the first figure: every figure of time follows (the
    // Allan deviation is the whole run's, as its caption says).
    const before = await layouts();
    const rate = before.find((f) => f.id === 'fig-rate').panels[0];
    await page.locator('#fig-rate').scrollIntoViewIfNeeded();
    const box = await page.locator('#fig-rate').boundingBox();
    const at = (fraction) => box.x + rate.rect[0] + fraction * (rate.rect[2] - rate.rect[0]);
    const yMid = box.y + (rate.rect[1] + rate.rect[3]) / 2;
    await page.mouse.move(at(0.3), yMid);
    await page.waitForFunction(() => document.getElementById('readout-rate').textContent !== '', null, { timeout: 10_000 });
    const readout = await page.textContent('#readout-rate');
    const hover = await page.evaluate(() => {
      const shown = (e) => e && !e.hidden && e.getBoundingClientRect().width > 0;
      const figureOf = (id) => document.getElementById(id).closest('figure');
      return {
        floating: getComputedStyle(document.getElementById('readout-rate')).position === 'absolute',
        readoutInside: (() => { const r = document.getElementById('readout-rate').getBoundingClientRect(); const f = figureOf('fig-rate').getBoundingClientRect(); return r.top >= f.top && r.bottom <= f.bottom; })(),
        crosshairs: [...document.querySelectorAll('#figures .canvas-box')].filter((b) => shown(b.querySelector('.cursor'))).map((b) => b.dataset.key),
        rateFigureHeight: figureOf('fig-rate').getBoundingClientRect().height,
      };
    });
    await page.mouse.move(5, 5);
    const afterLeave = await page.evaluate(() => ({ readoutHidden: document.getElementById('readout-rate').hidden, crosshairs: [...document.querySelectorAll('#figures .cursor')].filter((c) => !c.hidden).length }));
    check('a hover readout gives t, ω, Θ and the residual', () => assert.match(readout, /t = [\d.]+ h · ω = -?[\d.]+ deg\/h · Θ = -?[\d.]+ arcsec · residual -?[\d.]+ arcsec/));
    check('the readout floats beside the pointer, the same instant is marked in every time figure, and both go when the pointer leaves', () => {
      assert.ok(hover.floating && hover.readoutInside, JSON.stringify(hover));
      for (const key of ['fig-rate', 'fig-theta4', 'fig-theta3', 'fig-sfc-change', 'fig-corrected']) assert.ok(hover.crosshairs.includes(key), JSON.stringify(hover));
      assert.ok(!hover.crosshairs.includes('fig-allan'), 'a crosshair on the Allan deviation, which has no time axis');
      assert.deepEqual(afterLeave, { readoutHidden: true, crosshairs: 0 });
    });
    await page.mouse.move(at(0.3), yMid);
    const t = (fraction) => rate.x_range[0] + ((at(fraction) - box.x - rate.rect[0]) / (rate.rect[2] - rate.rect[0])) * (rate.x_range[1] - rate.x_range[0]);
    await redrawn(async () => {
      await page.mouse.down();
      await page.mouse.move(at(0.45), yMid, { steps: 4 });
      await page.mouse.move(at(0.6), yMid, { steps: 4 });
      await page.mouse.up();
    });
    const zoomed = await layouts();
    const windowShown = await page.evaluate(() => [document.getElementById('window-from').value, document.getElementById('window-to').value, document.getElementById('window-note').textContent]);
    const windowFieldsFit = await page.evaluate(() => ['window-from', 'window-to'].map((id) => { const e = document.getElementById(id); return e.scrollWidth <= e.clientWidth; }));
    check('a dragged window\'s hours fit their fields (rounded to the window)', () => assert.deepEqual(windowFieldsFit, [true, true], JSON.stringify(windowShown)));
    check('zoom by drag changes every figure\'s window (all time axes; the Allan deviation stays the whole run\'s)', () => {
      const [a, b] = [t(0.3), t(0.6)];
      let timeAxes = 0;
      for (const f of zoomed.filter((f) => f.id.startsWith('fig-'))) {
        for (const p of f.panels.filter((p) => p.time_axis)) {
          timeAxes++;
          const pad = 0.1 * (b - a);
          assert.ok(p.x_range[0] >= a - pad && p.x_range[1] <= b + pad && p.x_range[0] < a + pad && p.x_range[1] > b - pad, `${f.id}: ${p.x_range} for ${a}…${b}`);
        }
      }
      assert.equal(timeAxes, 8, 'time axes of the six time figures (two in each Θ figure)');
      assert.deepEqual(zoomed.find((f) => f.id === 'fig-allan').panels[0].x_range, before.find((f) => f.id === 'fig-allan').panels[0].x_range);
      assert.ok(Math.abs(Number(windowShown[0]) - a) < 0.01 && Math.abs(Number(windowShown[1]) - b) < 0.01, JSON.stringify(windowShown));
      assert.match(windowShown[2], /the numbers are the whole run's/);
    });
    await checkFigures('zoomed by drag');
    await redrawn(() => page.dblclick('#fig-theta4'));
    const reset = await layouts();
    check('a double-click shows the whole run again', () => {
      assert.deepEqual(reset.find((f) => f.id === 'fig-rate').panels[0].x_range, rate.x_range);
    });
    // A narrow window: tick labels stay unique (2, 2.005, 2.01 … not 2, 2, 2.01).
    await page.fill('#window-from', '2');
    await page.fill('#window-to', '2.02');
    await redrawn(() => page.click('#window-form button[type=submit]'));
    await checkFigures('zoomed to 2 … 2.02 h');
    // A window outside the run: said at the window, the figures unchanged.
    await page.fill('#window-from', '50');
    await page.fill('#window-to', '60');
    await page.click('#window-form button[type=submit]');
    await page.waitForFunction(() => document.getElementById('window-error').textContent !== '', null, { timeout: 10_000 });
    const outside = await page.textContent('#window-error');
    const stillZoomed = (await layouts()).find((f) => f.id === 'fig-rate').panels[0].x_range;
    check('a window outside the run leaves the figures as they were', () => assert.ok(stillZoomed[0] > 1.99 && stillZoomed[1] < 2.03, String(stillZoomed)));
    check('a window outside the run gets a clear message at the window', () => assert.match(outside, /the window 50\.000 … 60\.000 h holds 0 revolutions of this run \(it runs 0\.000 … 3\.\d{3} h; at least 10 are needed\)$/));
    await redrawn(() => page.click('#window-reset'));
    const afterReset = await page.textContent('#window-error');
    check('the window message goes when the window is reset', () => assert.equal(afterReset, ''));

    // The series CSV is a test record too.
    const [csvDownload] = await Promise.all([page.waitForEvent('download'), page.click('#download-csv')]);
    const csvText = await readFile(await csvDownload.path(), 'utf8');
    check('the series CSV export carries the provenance', () => {
      const head = csvText.split('\n').slice(0, 8).join('\n');
      assert.match(head, /^# Title: Per-revolution series — warn\.csv/);
      assert.match(head, /# Software: rlg-sfc \d/);
      assert.match(head, /# Creation Time: \d{4}-\d\d-\d\dT/);
      assert.ok(head.includes(warnSha), head);
      assert.match(head, /# Description: K_n = .* θ = 1°, paper estimate/);
      assert.ok(csvText.includes('\nrevolution,t_s,period_s'));
      // The header and one row per revolution (made in parts, joined).
      const rows = csvText.trimEnd().split('\n').filter((l) => !l.startsWith('#'));
      assert.equal(rows.length, 8001);
      assert.match(rows[8000], /^8000,/);
    });

    // "Fit this window": a new analysis of the window's revolutions, a run of
    // its own, labelled as a window fit in the list, the JSON and the report.
    await page.fill('#window-from', '1');
    await page.fill('#window-to', '2');
    await redrawn(() => page.click('#window-form button[type=submit]'));
    await redrawn(() => page.click('#window-fit'));
    const fitName = await page.textContent('#run-name');
    const fitTerms = await page.$$eval('#terms .term', (ts) => ts.map((t) => ({ verdict: t.dataset.verdict, size: parseFloat(getComputedStyle(t.querySelector('.num')).fontSize), weight: Number(getComputedStyle(t.querySelector('.num')).fontWeight) })));
    check('a number its verdict does not support is not a headline: small and plain beside the supported ones', () => {
      const body = 15; // px, the page's text
      for (const t of fitTerms.filter((t) => t.verdict !== 'ok')) assert.ok(t.size < body && t.weight < 600, JSON.stringify(fitTerms));
      for (const t of fitTerms.filter((t) => t.verdict === 'ok')) assert.ok(t.size >= 13.5 && t.weight >= 600, JSON.stringify(fitTerms));
    });
    console.log(`info the window fit's terms: ${fitTerms.map((t) => t.verdict).join(', ')}`);
    const [fitJsonDownload] = await Promise.all([page.waitForEvent('download'), page.click('#download-json')]);
    const fitJson = JSON.parse(await readFile(await fitJsonDownload.path(), 'utf8'));
    const [fitHtmlDownload] = await Promise.all([page.waitForEvent('download'), page.click('#download-html')]);
    const fitHtml = await readFile(await fitHtmlDownload.path(), 'utf8');
    check('a window fit is a new analysis, labelled as such in the page, the JSON and the report', () => {
      assert.equal(fitName, 'warn.csv — window fit 1.000 … 2.000 h');
      const run = fitJson.runs.find((r) => r.name === fitName);
      assert.ok(run, JSON.stringify(fitJson.runs.map((r) => r.name)));
      assert.ok(run.notes.some((n) => new RegExp(`^window fit: a new analysis of revolutions \\d+ … \\d+ of warn\\.csv, SHA-256 ${warnSha} \\(t = 1\\.000 … 2\\.000 h\\) only`).test(n)), JSON.stringify(run.notes));
      const whole = fitJson.runs.find((r) => r.name === 'warn.csv');
      assert.ok(run.revolutions > 2000 && run.revolutions < whole.revolutions / 2, `${run.revolutions} of ${whole.revolutions}`);
      assert.ok(fitHtml.includes('warn.csv — window fit 1.000 … 2.000 h') && fitHtml.includes('window fit: a new analysis'));
    });
    await page.click('#run-list li:last-child button.remove');
    await page.waitForFunction(() => document.querySelectorAll('#run-list li').length === 2 && document.getElementById('run-name').textContent === 'warn.csv', null, { timeout: 20_000 });

    // Five runs: the comparison is the main view; its rows select the run.
    await redrawn(() => page.setInputFiles('#file-input', fiveMore.map((f) => path.join(work, f))));
    const shownAfterDrop = await page.textContent('#run-name');
    check('a drop shows its first file, not the run shown before it', () => assert.equal(shownAfterDrop, fiveMore[0]));
    const order = await page.evaluate(() => {
      const c = document.getElementById('comparison');
      return [!c.hidden, c.compareDocumentPosition(document.getElementById('run-view')) === Node.DOCUMENT_POSITION_FOLLOWING];
    });
    const compare = await page.$$eval('#compare-table tbody tr', (rows) => rows.map((r) => [...r.cells].map((c) => c.textContent)));
    check('with two or more runs the comparison leads, with ± and marked verdicts per run', () => {
      assert.deepEqual(order, [true, true]);
      assert.equal(compare.length, 5, JSON.stringify(compare));
      assert.ok(compare.every((r) => r.slice(2).every((c) => /±/.test(c))), JSON.stringify(compare[0]));
      assert.ok(compare.some((r) => r.some((c) => /not supported/.test(c))), 'a marked verdict');
    });
    // A row's button selects its run; the focus stays on it.
    await page.focus('#compare-table tbody tr:nth-child(3) button.select-run');
    const third = await page.textContent('#compare-table tbody tr:nth-child(3) button.select-run');
    await redrawn(() => page.keyboard.press('Enter'));
    const selected = await page.evaluate(() => [document.getElementById('run-name').textContent, document.activeElement?.textContent, document.activeElement?.closest('table')?.id]);
    check('a comparison row selects its run and keeps the focus', () => assert.deepEqual(selected, [third, third, 'compare-table']));
    // The same file again: recognised by its SHA-256, not compared with itself.
    await page.setInputFiles('#file-input', [path.join(work, fiveMore[0])]);
    await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li').length === 7, null, { timeout: 60_000 });
    const duplicate = await page.$eval('#run-list li:last-child', (li) => [li.dataset.ok, li.textContent]);
    const compareAfterDuplicate = await page.$$eval('#compare-table tbody tr', (rows) => rows.length);
    check('the same file loaded twice is recognised by its content hash', () => {
      assert.equal(duplicate[0], 'false');
      assert.match(duplicate[1], /the same bytes as r1\.csv \(SHA-256 [0-9a-f]{12}…\), which is already loaded/);
      assert.equal(compareAfterDuplicate, 5);
    });
    const compareFit = await page.evaluate(() => {
      const box = document.querySelector('#comparison .table-scroll');
      const layout = JSON.parse(document.getElementById('compare-canvas').dataset.layout ?? '{"panels":[]}');
      return { scroll: box.scrollWidth - box.clientWidth, dotTicks: layout.panels.slice(1).map((p) => p.y_ticks.filter((t) => t !== '').length) };
    });
    check('at 1366 px the comparison table fits its box, and each dot plot has at least three ticks', () => {
      assert.ok(compareFit.scroll <= 0, JSON.stringify(compareFit));
      assert.equal(compareFit.dotTicks.length, 5, JSON.stringify(compareFit));
      assert.ok(compareFit.dotTicks.every((n) => n >= 3), JSON.stringify(compareFit));
    });
    await checkFigures('five runs');
    await axe('five runs');
    await page.screenshot({ path: path.join(out, 'page-1366-runs.png'), fullPage: true, caret: 'initial' });
    // Removing a run from the keyboard keeps the focus in the run list.
    await page.focus('#run-list li:nth-child(3) button.remove');
    await page.keyboard.press('Enter');
    await page.waitForFunction(() => document.querySelectorAll('#run-list li').length === 6, null, { timeout: 20_000 });
    const afterRemove = await page.evaluate(() => [document.activeElement?.closest('#run-list') !== null, document.activeElement?.dataset.focus ?? '', document.getElementById('status').textContent]);
    check('removing a run keeps the focus in the run list, and the status is current', () => {
      assert.ok(afterRemove[0], JSON.stringify(afterRemove));
      assert.match(afterRemove[1], /^remove:/);
      assert.match(afterRemove[2], /^4 runs analysed; 2 files not analysed/);
    });
    // A choice of files with a campaign manifest goes to the test campaign,
    // and "Test campaign" at the top leads there.
    await page.evaluate(() => {
      globalThis.campaignHandOver = null;
      document.addEventListener('rlg-sfc:campaign', (e) => { globalThis.campaignHandOver = { manifest: e.detail.manifest?.name, files: e.detail.files.map((f) => f.name) }; });
    });
    const runsBefore = await page.$$eval('#run-list li', (l) => l.length);
    await writeFile(path.join(work, 'manifest.csv'), 'file,serial,rate_deg_s,direction\nr1.csv,G1,243,cw\nr2.csv,G1,243,ccw\n');
    await page.setInputFiles('#file-input', [path.join(work, 'manifest.csv'), path.join(work, 'r1.csv'), path.join(work, 'r2.csv')]);
    await page.waitForFunction(() => globalThis.campaignHandOver !== null, null, { timeout: 10_000 });
    const handOver = await page.evaluate(() => ({ detail: globalThis.campaignHandOver, status: document.getElementById('status').textContent, runs: document.querySelectorAll('#run-list li').length }));
    await page.click('#nav-campaign');
    const jumped = await page.evaluate(() => ({ focus: document.activeElement?.id, top: document.getElementById('campaign').getBoundingClientRect().top, height: window.innerHeight }));
    check('files with a campaign manifest go to the test campaign, not the run list, and "Test campaign" at the top leads there', () => {
      assert.deepEqual(handOver.detail, { manifest: 'manifest.csv', files: ['r1.csv', 'r2.csv'] });
      assert.equal(handOver.runs, runsBefore);
      assert.match(handOver.status, /manifest\.csv is a campaign manifest: 2 run files went to the test campaign/);
      assert.equal(jumped.focus, 'h-campaign');
      assert.ok(jumped.top >= -2 && jumped.top < jumped.height - 40, JSON.stringify(jumped));
    });
    check('no page errors at 1366 px', () => assert.deepEqual(errors, []));
    await context.close();

    // Five runs on a phone, and on a wide screen.
    for (const [width, height, name] of [[390, 844, 'page-390.png'], [1920, 1080, 'page-1920.png']]) {
      const ctx = await browser.newContext({ viewport: { width, height } });
      const p = await ctx.newPage();
      await p.goto(origin + '/');
      await p.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
      await p.setInputFiles('#file-input', [path.join(work, 'warn.csv'), ...fiveMore.slice(0, 4).map((f) => path.join(work, f))]);
      await p.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#compare-table tbody tr').length === 5, null, { timeout: 60_000 });
      await p.waitForTimeout(800);
      const geometry = await p.evaluate(() => ({
        scroll: document.documentElement.scrollWidth - window.innerWidth,
        resultsFirst: document.querySelector('.main').getBoundingClientRect().top < document.querySelector('.side').getBoundingClientRect().top,
        figure: document.getElementById('fig-rate').getBoundingClientRect().width,
        removeButtons: [...document.querySelectorAll('#run-list button.remove')].every((b) => b.getBoundingClientRect().right <= window.innerWidth),
      }));
      check(`five runs at ${width} px: no sideways scroll${width < 900 ? ', results first' : ', figures use the width'}`, () => {
        assert.equal(geometry.scroll, 0, JSON.stringify(geometry));
        assert.ok(geometry.removeButtons, 'a remove button off screen');
        if (width < 900) assert.ok(geometry.resultsFirst, JSON.stringify(geometry));
        else assert.ok(geometry.figure >= 600, JSON.stringify(geometry));
      });
      await p.screenshot({ path: path.join(out, name), fullPage: width < 900, caret: 'initial' });
      if (width < 900) await p.screenshot({ path: path.join(out, name.replace('.png', '-top.png')), caret: 'initial' });
      await ctx.close();
    }
  }

  // ---- a million revolutions, and a batch of 50 runs -----------------------------
  // Measured, not asserted: how long from the drop to every number and figure,
  // and the longest main-thread stall while the worker reads and fits.
  {
    execFileSync(cli, ['simulate', '--revolutions', '1000000', '--seed', '12', '-o', path.join(work, 'run-1M.csv')]);
    // `count` simulated runs of `revolutions` in work/`folder`, seeds from `seed`.
    const simulatedRuns = async (folder, stem, count, revolutions, seed) => {
      const dir = path.join(work, folder);
      await mkdir(dir, { recursive: true });
      const digits = String(count - 1).length;
      return Array.from({ length: count }, (_, k) => {
        const f = path.join(dir, `${stem}-${String(k).padStart(digits, '0')}.csv`);
        execFileSync(cli, ['simulate', '--revolutions', String(revolutions), '--seed', String(seed + k), '-o', f]);
        return f;
      });
    };
    const batchFiles = await simulatedRuns('batch', 'run', 50, 20000, 100);
    const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
    const page = await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    await page.goto(origin + '/');
    await page.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
    const watch = () => page.evaluate(() => {
      globalThis.maxGap = 0;
      globalThis.progressSeen = false;
      let last = performance.now();
      const tick = (now) => {
        globalThis.maxGap = Math.max(globalThis.maxGap, now - last);
        last = now;
        if (!document.getElementById('progress').hidden) globalThis.progressSeen = true;
        if (document.body.dataset.state !== 'ready' || !globalThis.stopWatch) requestAnimationFrame(tick);
      };
      globalThis.stopWatch = false;
      requestAnimationFrame(tick);
    });
    const stop = () => page.evaluate(() => { globalThis.stopWatch = true; return { maxGap: globalThis.maxGap, progressSeen: globalThis.progressSeen }; });
    await watch();
    await page.setInputFiles('#file-input', [path.join(work, 'run-1M.csv')]);
    await page.waitForFunction(() => document.body.dataset.state === 'ready' && /run-1M/.test(document.getElementById('run-name').textContent), null, { timeout: 120_000 });
    const million = await stop();
    const millionMs = Number(await page.getAttribute('body', 'data-last-ms'));
    const millionRevs = await page.$eval('#numbers tbody', (b) => [...b.rows].find((r) => r.cells[0].textContent === 'revolutions').cells[1].textContent);
    const millionPhases = await page.getAttribute('body', 'data-phases-ms');
    const millionAlpha = await page.evaluate(() => ({
      notIdentifiable: [...document.querySelectorAll('#warnings li')].some((li) => /α not identifiable/.test(li.textContent)),
      cards: [...document.querySelectorAll('#cards .card')].slice(0, 2).map((c) => c.dataset.verdict),
    }));
    check('the α and 1/α cards carry the run\'s verdict on α', () => {
      assert.deepEqual(millionAlpha.cards, millionAlpha.notIdentifiable ? ['not_identifiable', 'not_identifiable'] : ['ok', 'ok'], JSON.stringify(millionAlpha));
    });
    console.log(`info 1 000 000 revolutions: α ${millionAlpha.notIdentifiable ? 'not identifiable' : 'identifiable'}`);
    console.log(`info 1 000 000 revolutions (${(await readFile(path.join(work, 'run-1M.csv'))).length / 1e6} MB): ${millionMs} ms from drop to all numbers and figures (in the worker, ms: ${millionPhases}); longest main-thread frame gap ${Math.round(million.maxGap)} ms`);
    await watch();
    const t0 = Date.now();
    await page.setInputFiles('#file-input', batchFiles);
    await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li[data-ok="true"]').length >= 51, null, { timeout: 300_000 });
    const batchStats = await stop();
    const batchPhases = await page.getAttribute('body', 'data-phases-ms');
    console.log(`info 50 runs of 20 000 revolutions: ${Date.now() - t0} ms for the batch (in the worker, ms: ${batchPhases}); longest main-thread frame gap ${Math.round(batchStats.maxGap)} ms`);
    const compareRows = await page.$$eval('#compare-table tbody tr', (rows) => rows.length);
    const swatches = await page.$$eval('#compare-table tbody .swatch', (ss) => ss.map((s) => s.className));
    check('past seven runs the comparison tells runs apart by marker as well as colour (ring for 8–14, cross for 15–21)', () => {
      assert.match(swatches[0], /c0 $/);
      assert.match(swatches[7], /c0 ring/);
      assert.match(swatches[14], /c0 cross/);
      assert.match(swatches[8], /c1 ring/);
    });
    check('a 1M-revolution run and a 50-run batch are analysed in the worker with a progress bar', () => {
      assert.equal(millionRevs, '1000000');
      assert.ok(million.progressSeen && batchStats.progressSeen, 'progress bar shown');
      assert.equal(compareRows, 51);
      assert.deepEqual(errors, []);
    });
    await page.screenshot({ path: path.join(out, 'page-batch.png'), caret: 'initial' });
    // 200 short runs dropped at once: the main thread lists and queues them
    // without a long stall (a batch of 200 once froze it for 2.1 s).
    const manyFiles = await simulatedRuns('many', 'short', 200, 1500, 500);
    await watch();
    const t1 = Date.now();
    await page.setInputFiles('#file-input', manyFiles);
    await page.waitForSelector('#run-list li.pending', { timeout: 60_000 });
    await page.screenshot({ path: path.join(out, 'page-many.png'), caret: 'initial' });
    await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li[data-ok="true"]').length >= 251, null, { timeout: 300_000 });
    const many = await stop();
    console.log(`info 200 runs of 1500 revolutions dropped at once: ${Date.now() - t1} ms for the batch; longest main-thread frame gap ${Math.round(many.maxGap)} ms`);
    check('200 files dropped at once are all analysed and the main thread never stalls for a second', () => {
      assert.ok(many.maxGap < 1000, `longest frame gap ${many.maxGap} ms`);
      assert.deepEqual(errors, []);
    });
    await context.close();
  }

  // ---- the campaign view: 200 runs and their manifest, with progress ------------
  {
    const dir = path.join(work, 'campaign');
    execFileSync(cli, ['simulate', '--campaign', dir, '--gyros', '9', '--seed', '2']);
    const files = (await readdir(dir)).filter((f) => f.startsWith('SIM-')).sort().slice(0, 200).map((f) => path.join(dir, f));
    // The manifest of these 200 files (one naming a file not given is an error).
    const names = new Set(files.map((f) => path.basename(f)));
    const manifestLines = (await readFile(path.join(dir, 'manifest.csv'), 'utf8')).trim().split('\n');
    const manifest = path.join(dir, 'manifest-200.csv');
    await writeFile(manifest, [manifestLines[0], ...manifestLines.slice(1).filter((l) => names.has(l.split(',')[0]))].join('\n') + '\n');
    // Run from the folder with bare names, as the page knows its files.
    const cliCampaign = JSON.parse(execFileSync(cli, ['campaign', '--json', '--manifest', manifest, ...files.map((f) => path.basename(f))], { cwd: dir, maxBuffer: 1 << 28 }).toString());
    const context = await browser.newContext({ viewport: { width: 1400, height: 1000 }, acceptDownloads: true });
    const page = await context.newPage();
    const errors = [];
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    page.on('pageerror', (e) => errors.push(String(e)));
    await page.goto(origin + '/');
    await page.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
    await page.waitForSelector('#campaign:not([hidden])');
    await page.setInputFiles('#campaign-files', files);
    await page.setInputFiles('#campaign-manifest', [manifest]);
    const t0 = Date.now();
    await page.click('#campaign-form button[type="submit"]');
    // Progress: the bar moves while the worker analyses the files.
    await page.waitForFunction(() => { const b = document.getElementById('campaign-progress'); return !b.hidden && b.value > 0 && b.value < b.max; }, null, { timeout: 60_000 });
    const midway = await page.$eval('#campaign-status', (s) => s.textContent);
    await page.waitForFunction(() => document.getElementById('campaign').dataset.runs === '200', null, { timeout: 300_000 });
    const seconds = (Date.now() - t0) / 1000;
    console.log(`info campaign of 200 runs on the page: ${seconds.toFixed(1)} s`);
    const [download] = await Promise.all([page.waitForEvent('download'), page.click('#campaign-json')]);
    const pageCampaign = JSON.parse(await readFile(await download.path(), 'utf8'));
    const [htmlDownload] = await Promise.all([page.waitForEvent('download'), page.click('#campaign-html')]);
    const campaignHtml = await readFile(await htmlDownload.path(), 'utf8');
    const [parquetDownload] = await Promise.all([page.waitForEvent('download'), page.click('#campaign-parquet')]);
    check('the campaign\'s downloads are named from the gyros\' serials and the date', () => {
      for (const [d, what] of [[download, 'campaign.json'], [htmlDownload, 'campaign.html'], [parquetDownload, 'fleet.parquet']]) {
        assert.match(d.suggestedFilename(), new RegExp(`^SIM-\\d+\\+8_\\d{4}-\\d{2}-\\d{2}-${what.replace('.', '\\.')}$`));
      }
    });
    // Read back by pyarrow, independent of the Rust writer.
    const fleet = JSON.parse(execFileSync('python3', ['-c', [
      'import json, sys, pyarrow.parquet as pq',
      'f = pq.ParquetFile(sys.argv[1]); t = f.read()',
      'meta = {k.decode(): v.decode() for k, v in (f.metadata.metadata or {}).items()}',
      'print(json.dumps({"rows": t.num_rows, "format": meta.get("format"), "file": t.column("file").to_pylist(), "sha256": t.column("sha256").to_pylist(), "status": t.column("status").to_pylist()}))',
    ].join('\n'), await parquetDownload.path()]).toString());
    const fileHashes = new Map(await Promise.all(files.map(async (f) => [path.basename(f), await sha256(f)])));
    const gyroTables = await page.$$eval('.campaign-gyro', (s) => s.length);
    await page.screenshot({ path: path.join(out, 'page-campaign.png'), caret: 'initial', fullPage: true });
    check('the page writes the campaign\'s fleet table as Parquet: pyarrow reads one row per file with its SHA-256', () => {
      assert.equal(fleet.format, 'rlg-sfc-fleet/1');
      assert.equal(fleet.rows, 200);
      assert.deepEqual([...fleet.file].sort(), [...fileHashes.keys()].sort());
      fleet.file.forEach((name, k) => assert.equal(fleet.sha256[k], fileHashes.get(name), name));
      assert.ok(fleet.status.every((s) => s === 'ok'), fleet.status.join());
    });
    check('a 200-run campaign with its manifest is analysed on the page with progress, as the CLI does', () => {
      assert.match(midway, /Analysed \d+ of 200 runs/);
      assert.equal(pageCampaign.format, 'rlg-sfc-campaign/1');
      assert.equal(pageCampaign.runs.length, 200);
      assert.equal(gyroTables, pageCampaign.gyros.length);
      // 1e-4: the pooled α of hour-long runs (α barely identified) carries
      // wasm's and glibc's last-bit exp() differences up to ~1e-5.
      closeEnough(pageCampaign.gyros, cliCampaign.gyros, 'gyros', 1e-4);
      assert.match(campaignHtml, /Test campaign: scale-factor report/);
      assert.ok(!/(src|href)=["']?(https?:)?\/\//i.test(campaignHtml), 'external reference in the campaign report');
      assert.deepEqual(errors, []);
    });
    // The figures: every figure a gyro can have is a canvas with a text
    // alternative and drawn pixels; the others say why not.
    await page.waitForFunction(() => document.getElementById('campaign').dataset.figures, null, { timeout: 120_000 });
    const figures = await page.$$eval('#campaign-result .campaign-figure', (all) => all.map((f) => {
      const canvas = f.querySelector('canvas');
      if (!canvas) return { id: f.dataset.figure, note: f.querySelector('p')?.textContent ?? '' };
      const { data } = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height);
      const colours = new Set();
      let inked = 0;
      for (let k = 0; k < data.length; k += 4 * 7) {
        colours.add((data[k] << 16) | (data[k + 1] << 8) | data[k + 2]);
        if (data[k] + data[k + 1] + data[k + 2] < 600) inked++;
      }
      return { id: f.dataset.figure, role: canvas.getAttribute('role'), label: canvas.getAttribute('aria-label') ?? '', colours: colours.size, inked: inked / (data.length / 28), width: canvas.width };
    }));
    const campaignText = await page.$eval('#campaign-result', (r) => r.innerText);
    const rounded = await page.$$eval('#campaign-result .campaign-gyro table', (tables) => tables.flatMap((t) => {
      const head = [...t.tHead.rows[0].cells].map((c) => c.textContent);
      const [v, s] = [head.findIndex((h) => /^(value|pooled|K − K_n)/.test(h)), head.indexOf(head.find((h) => h.startsWith('± 1σ')))];
      if (v < 0 || s < 0) return [];
      return [...t.tBodies[0].rows].map((r) => [r.cells[0].textContent, r.cells[v].textContent, r.cells[s].textContent]).filter((r) => r[2]);
    }));
    check('the campaign view draws the five items of a scale-factor test per gyro: K against rate with the nonlinearity, cw against ccw, K against soak, the forest plot, the runs\' table', () => {
      assert.equal(figures.length, 4 * pageCampaign.gyros.length);
      for (const f of figures.filter((x) => x.role !== undefined)) {
        assert.equal(f.role, 'img', f.id);
        assert.ok(f.label.length > 30 && !/_per_|_ppm|_arcsec/.test(f.label), `${f.id}: ${f.label}`);
        assert.ok(f.colours >= 4 && f.inked > 0.005, `${f.id}: ${f.colours} colours, ${f.inked} inked`);
      }
      assert.ok(figures.filter((f) => f.role === 'img').length >= 3 * pageCampaign.gyros.length, JSON.stringify(figures.map((f) => f.id + (f.note ?? ''))));
      figures.filter((f) => f.note !== undefined).forEach((f) => assert.match(f.note, /^(One|Only|No|Too few|Fewer)/, f.id));
      assert.equal(campaignText.match(/Runs of gyro/g)?.length, pageCampaign.gyros.length);
    });
    check('the campaign view is labelled (no raw keys) and rounded as the run view (σ to two digits, the value to its decimal)', () => {
      for (const raw of ['alpha_per_s', 'thermal_delay_s', 'dsfc1_ppm_per_h', 'scale_factor_pulse_per_arcsec', '_ppm_per_c']) assert.ok(!campaignText.includes(raw), raw);
      for (const label of ['thermal delay 1/α (s)', 'ΔSFC1 (ppm/h)', 'α (1/s)', 'scale factor K (pulse/arcsec)', 'runs pooled']) assert.ok(campaignText.includes(label), label);
      assert.ok(rounded.length > 10 * pageCampaign.gyros.length, `${rounded.length} rounded cells`);
      const decimals = (t) => (t.split('.')[1] ?? '').length;
      for (const [what, value, sigma] of rounded) {
        assert.ok(!/e/.test(value + sigma), `${what}: ${value} ± ${sigma}`);
        assert.equal(decimals(value), decimals(sigma), `${what}: ${value} ± ${sigma}`);
        // Two significant digits, or "100" where σ rounded up to the next decade (0.00998 → 0.0100).
        if (decimals(sigma)) assert.match(sigma.replace(/\D/g, '').replace(/^0+/, ''), /^(\d\d|100)$/, `${what}: σ ${sigma}`);
      }
    });
    check('α and 1/α of each gyro are one pool: the same runs, one the other\'s reciprocal', () => {
      for (const g of pageCampaign.gyros) {
        const [a, d] = [g.repeatability.alpha_per_s, g.repeatability.thermal_delay_s];
        if (!a) continue;
        assert.equal(a.runs, d.runs, g.serial);
        assert.ok(Math.abs(a.pooled * d.pooled - 1) < 1e-9, `${g.serial}: ${a.pooled} × ${d.pooled}`);
      }
      for (const c of pageCampaign.charts.filter((c) => ['alpha_per_s', 'thermal_delay_s'].includes(c.term))) assert.ok(c.log_scale && c.limits[0] > 0, c.term);
    });
    await page.evaluate(axeSource);
    const campaignViolations = await page.evaluate(async () => (await globalThis.axe.run(document.getElementById('campaign'), { resultTypes: ['violations'] })).violations
      .map((v) => `${v.id} (${v.impact}): ${v.nodes.slice(0, 3).map((n) => n.target.join(' ')).join(', ')}`));
    check('axe-core reports no violations: the campaign view with its figures', () => assert.deepEqual(campaignViolations, []));
    await page.$eval('#campaign', (s) => s.scrollIntoView());
    await page.screenshot({ path: path.join(out, 'campaign-1366.png'), caret: 'initial' });
    // A phone: no sideways scroll, the figures redrawn at its width.
    await page.setViewportSize({ width: 390, height: 844 });
    await page.waitForFunction(() => [...document.querySelectorAll('canvas.campaign-plot')].every((c) => c.width > 0 && c.width <= 390 * (window.devicePixelRatio || 1)), null, { timeout: 60_000 });
    const phone = await page.evaluate(() => ({ scroll: document.documentElement.scrollWidth, wide: [...document.querySelectorAll('#campaign *')].filter((e) => e.getBoundingClientRect().right > 391 && !e.closest('.campaign-table')).map((e) => e.tagName + '.' + e.className).slice(0, 5) }));
    await page.$eval('.campaign-figures', (s) => s.scrollIntoView());
    await page.screenshot({ path: path.join(out, 'campaign-390.png'), caret: 'initial' });
    check('the campaign view at 390 px does not scroll sideways (wide tables scroll in their own box)', () => {
      assert.ok(phone.scroll <= 390, `scrollWidth ${phone.scroll}`);
      assert.deepEqual(phone.wide, []);
    });
    await page.setViewportSize({ width: 1400, height: 1000 });
    // Cancel during the analysis: the worker stops, nothing is shown as done.
    await page.click('#campaign-form button[type="submit"]');
    await page.waitForFunction(() => { const b = document.getElementById('campaign-progress'); return !b.hidden && b.value > 0; }, null, { timeout: 60_000 });
    const cancelVisible = await page.isVisible('#campaign-cancel');
    await page.click('#campaign-cancel');
    await page.waitForTimeout(1500);
    const cancelled = await page.evaluate(() => ({ status: document.getElementById('campaign-status').textContent, bar: document.getElementById('campaign-progress').hidden, runs: document.getElementById('campaign').dataset.runs, submit: document.querySelector('#campaign-form button[type="submit"]').disabled, cancel: document.getElementById('campaign-cancel').hidden }));
    check('Cancel stops a campaign analysis: the status says so, the form is ready again', () => {
      assert.ok(cancelVisible, 'Cancel shown during the analysis');
      assert.match(cancelled.status, /^Analysis cancelled after \d+ of 200 runs/);
      assert.deepEqual([cancelled.bar, cancelled.runs, cancelled.submit, cancelled.cancel], [true, undefined, false, true]);
    });
    // The page's drop handler (app.js) hands a dropped campaign over with
    // the rlg-sfc:campaign event: Files built in the page, one gyro's runs.
    const oneGyro = files.filter((f) => path.basename(f).startsWith('SIM-001_'));
    const contents = await Promise.all(oneGyro.map(async (f) => [path.basename(f), await readFile(f, 'utf8')]));
    await page.evaluate((list) => {
      window.scrollTo(0, 0);
      const files = list.map(([name, body]) => new File([body], name, { type: 'text/csv' }));
      document.dispatchEvent(new CustomEvent('rlg-sfc:campaign', { detail: { files, manifest: null } }));
    }, contents);
    await page.waitForFunction((n) => document.getElementById('campaign').dataset.runs === String(n), oneGyro.length, { timeout: 120_000 });
    const handed = await page.evaluate(() => ({ focus: document.activeElement?.id, chosen: document.getElementById('campaign-files').files.length, top: document.getElementById('campaign').getBoundingClientRect().top, gyros: document.querySelectorAll('.campaign-gyro').length }));
    check('the rlg-sfc:campaign event shows the campaign view, puts the files in its form, focuses its heading and analyses them', () => {
      assert.equal(handed.chosen, oneGyro.length);
      assert.equal(handed.focus, 'h-campaign');
      assert.equal(handed.gyros, 1);
      assert.ok(handed.top < 1000, `the section's top at ${handed.top}`);
      assert.deepEqual(errors, []);
    });
    await context.close();
  }

  // ---- the single-file build, opened from disk ---------------------------------
  {
    const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
    const page = await context.newPage();
    const errors = [];
    const requests = [];
    page.on('console', (m) => { if (m.type() === 'error' || m.type() === 'warning') errors.push(m.text()); });
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('request', (r) => requests.push(r.url()));
    const fileUrl = 'file://' + path.join(dist, 'rlg-sfc.html');
    await page.goto(fileUrl);
    await page.waitForSelector('body[data-state="ready"]', { timeout: 30_000 });
    await page.setInputFiles('#file-input', [path.join(work, 'run-20k.csv')]);
    await page.waitForFunction(() => document.body.dataset.state === 'ready' && /run-20k/.test(document.getElementById('run-name').textContent), null, { timeout: 60_000 });
    const alphaText = await page.$eval('#numbers tbody', (b) => [...b.rows].find((r) => r.cells[0].textContent === 'α').cells[1].textContent);
    await page.screenshot({ path: path.join(out, 'single-file.png'), caret: 'initial' });
    check('rlg-sfc.html works from file:// with no server and analyses a run', () => {
      assert.ok(Math.abs(Number(alphaText) / cliJson.runs[0].alpha_per_s - 1) < 1e-3, alphaText);
      assert.deepEqual(requests.filter((u) => u !== fileUrl && !u.startsWith('blob:') && !u.startsWith('data:')), []);
      assert.deepEqual(errors, []);
    });
    await context.close();
  }
} finally {
  await browser.close();
  server.close();
}

if (failures.length) {
  console.log(`\n${failures.length} end-to-end check(s) failed`);
  process.exit(1);
}
console.log('\nend-to-end: all checks passed');
