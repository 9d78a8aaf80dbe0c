// The page's own numbers, in headless Chromium (/usr/bin/chromium) over a
// local server of a built dist/: navigation → ready with its example
// analysed and shown; a file's hand-over (the file input) → its run shown
// (the page's own `data-last-ms`); the bytes the page fetches on
// navigation, each gzipped at level 9 as a server would send it.
// Best of REPS, each in a fresh browser context (no cache).
//
//   node bench/page_bench.mjs DIST FILE [REPS]   → one JSON object on stdout
//
// scripts/bench.sh runs it on this tree's dist/ and puts it in RESULTS.md.
import { chromium } from 'playwright-core';
import { createServer } from 'node:http';
import { readFile } from 'node:fs/promises';
import { gzipSync } from 'node:zlib';
import path from 'node:path';

const [dist, file, repsArg] = process.argv.slice(2);
if (!dist || !file) {
  console.error('usage: node bench/page_bench.mjs DIST FILE [REPS]');
  process.exit(2);
}
const reps = Number(repsArg ?? 5);
const types = { '.html': 'text/html', '.js': 'text/javascript', '.css': 'text/css', '.wasm': 'application/wasm' };
const fetched = new Map();
const server = createServer(async (req, res) => {
  const url = new URL(req.url, 'http://localhost');
  const local = path.join(dist, decodeURIComponent(url.pathname === '/' ? '/index.html' : url.pathname));
  try {
    const body = await readFile(local);
    if (!fetched.has(url.pathname)) fetched.set(url.pathname, gzipSync(body, { level: 9 }).length);
    res.writeHead(200, { 'content-type': types[path.extname(local)] ?? 'application/octet-stream', 'cache-control': 'no-store' }).end(body);
  } catch {
    res.writeHead(404).end();
  }
});
await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
const origin = `http://127.0.0.1:${server.address().port}`;
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--no-sandbox'] });

const readyMs = [];
const shownMs = [];
let firstLoadGzipBytes = 0;
for (let k = 0; k < reps; k++) {
  const context = await browser.newContext({ viewport: { width: 1366, height: 768 } });
  const page = await context.newPage();
  fetched.clear();
  const t0 = Date.now();
  await page.goto(origin + '/');
  await page.waitForFunction(() => document.body.dataset.state === 'ready' && document.querySelectorAll('#run-list li').length > 0, null, { timeout: 60_000 });
  readyMs.push(Date.now() - t0);
  if (k === 0) firstLoadGzipBytes = [...fetched.values()].reduce((a, b) => a + b, 0);
  await page.setInputFiles('#file-input', [file]);
  const name = path.basename(file).replace(/[.*+?^${}()|[\]\\]/g, '\\$&');
  await page.waitForFunction((n) => document.body.dataset.state === 'ready' && new RegExp(n).test(document.getElementById('run-name').textContent), name, { timeout: 300_000 });
  shownMs.push(Number(await page.getAttribute('body', 'data-last-ms')));
  await context.close();
}
await browser.close();
server.close();
console.log(JSON.stringify({ reps, readyMs, shownMs, bestReadyMs: Math.min(...readyMs), bestShownMs: Math.min(...shownMs), firstLoadGzipBytes }));
