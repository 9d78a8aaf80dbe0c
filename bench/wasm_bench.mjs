// The rlg-sfc analysis in WebAssembly under node: the same wasm the page
// uses (target/wasm32-unknown-unknown/wasm/rlg_sfc.wasm), bound with
// `wasm-bindgen --target nodejs --out-dir target/bench-node`.
//
//   node bench/wasm_bench.mjs RUN.csv [--pkg target/bench-node] [--report OUT.json] [--after-example]
//
// Times what the page does with a dropped file: `new Session()`, the file
// read in 1 MiB chunks into `uploadBeginUnhashed`/`uploadChunk`/`uploadFinishHashed`
// with node's WebCrypto SHA-256 beside it, as the page's (parsed
// as it arrives, then both fits + uncertainties; `addFile` with the whole file
// when the reader leaves it to the general parser, as the page does),
// `reportJson()`. With `--after-example`, the session first analyses the
// embedded example, untimed, as the page's worker does when it opens, and
// removes it before the file's analysis, as the page does with the first
// file of the user's own: V8 compiles a wasm function with its optimizing
// tier only once it has run for a while, and the page's first file finds
// the module warmed by the example. Prints one JSON line: {file, bytes, load_s, analysis_s,
// read_s, add_file_s, report_s, max_rss_kb, wasm_memory_kb, baseline_rss_kb, alpha_per_s}.
// Run it once per repetition (a fresh process each time), so that the peak
// RSS belongs to one analysis.
import { readFileSync, writeFileSync, statSync, openSync, readSync, closeSync } from "node:fs";
import { createRequire } from "node:module";
import { resolve, basename } from "node:path";
import { performance } from "node:perf_hooks";

const args = process.argv.slice(2);
let file = null;
let pkg = "target/bench-node";
let reportPath = null;
let afterExample = false;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--pkg") pkg = args[++i];
  else if (args[i] === "--after-example") afterExample = true;
  else if (args[i] === "--report") reportPath = args[++i];
  else file = args[i];
}
if (!file) {
  console.error("usage: node bench/wasm_bench.mjs RUN.csv [--pkg DIR] [--report OUT.json]");
  process.exit(2);
}

const baselineRssKb = Math.round(process.memoryUsage().rss / 1024);
const t0 = performance.now();
const require = createRequire(import.meta.url);
const bindings = require(resolve(pkg, "rlg_sfc.js")); // compiles and instantiates the module
const t1 = performance.now();

const session = new bindings.Session();
const name = basename(file);
let exampleS = null;
if (afterExample) {
  const e0 = performance.now();
  session.addExample();
  exampleS = (performance.now() - e0) / 1000;
}
const t2 = performance.now();
const size = statSync(file).size;
const fd = openSync(file, "r");
const chunk = new Uint8Array(1 << 20);
// As the page: the browser's SHA-256 (node's WebCrypto) beside the
// engine's parsing, for files up to 64 MB (www/engine.js).
const subtle = globalThis.crypto?.subtle;
const digest =
  subtle && size <= 64 * 1024 * 1024
    ? subtle
        .digest("SHA-256", readFileSync(file))
        .then((d) => Array.from(new Uint8Array(d), (b) => b.toString(16).padStart(2, "0")).join(""))
        .catch(() => null)
    : null;
if (digest) session.uploadBeginUnhashed(name, size);
else session.uploadBegin(name, size);
let streamed = true;
for (;;) {
  const n = readSync(fd, chunk, 0, chunk.length, null);
  if (n === 0) break;
  if (!session.uploadChunk(chunk.subarray(0, n))) {
    streamed = false;
    break;
  }
}
closeSync(fd);
if (afterExample) session.removeExamples();
const hex = digest ? await digest : undefined;
let id = hex === undefined ? session.uploadFinish(name) : session.uploadFinishHashed(name, hex ?? "");
if (id === undefined) id = session.addFile(name, new Uint8Array(readFileSync(file)));
const t3 = performance.now();
const bytes = { length: size };
const json = session.reportJson();
const t4 = performance.now();

const report = JSON.parse(json);
if (!report.runs || report.runs.length !== 1) {
  console.error(`wasm: no analysis for ${file}: ${JSON.stringify(report.errors ?? report).slice(0, 500)}`);
  process.exit(1);
}
if (reportPath) writeFileSync(reportPath, json);
console.log(
  JSON.stringify({
    file,
    id,
    streamed,
    bytes: bytes.length,
    load_s: (t1 - t0) / 1000,
    read_s: (t2 - t1) / 1000,
    add_file_s: (t3 - t2) / 1000,
    report_s: (t4 - t3) / 1000,
    // Without the example: the session's creation too (t1); with it, from
    // the file's first chunk (t2).
    analysis_s: (t4 - (afterExample ? t2 : t1)) / 1000,
    example_s: exampleS,
    max_rss_kb: process.resourceUsage().maxRSS,
    // The module's linear memory (node counts it as "external"); it never
    // shrinks, so this is its high-water mark.
    wasm_memory_kb: Math.round(process.memoryUsage().external / 1024),
    baseline_rss_kb: baselineRssKb,
    alpha_per_s: report.runs[0].fit4.alpha_per_s,
  }),
);
