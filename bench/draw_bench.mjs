// The figures' own work in the page's wasm under node: the run analysed as
// the page does (after the embedded example, whose figures are drawn first
// so that V8 has optimised the drawing code, as in the page), then every
// figure drawn on a mock 2D context whose calls cost nothing.
//
//   node bench/draw_bench.mjs RUN.csv [--pkg target/bench-node] [--rounds 2]
//
// Prints one JSON line per round: the milliseconds of each figure and their
// total. Bind the module first:
//   wasm-bindgen --target nodejs --out-dir target/bench-node target/wasm32-unknown-unknown/wasm/rlg_sfc.wasm
//   echo '{"type":"commonjs"}' > target/bench-node/package.json
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { resolve } from "node:path";
import { performance } from "node:perf_hooks";

const args = process.argv.slice(2);
let file = null;
let pkg = "target/bench-node";
let rounds = 2;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--pkg") pkg = args[++i];
  else if (args[i] === "--rounds") rounds = Number(args[++i]);
  else file = args[i];
}
if (!file) {
  console.error("usage: node bench/draw_bench.mjs RUN.csv [--pkg DIR] [--rounds N]");
  process.exit(2);
}
const require = createRequire(import.meta.url);
const bindings = require(resolve(pkg, "rlg_sfc.js"));
// Every method a no-op; text 6 px per character.
const context = new Proxy(
  {},
  {
    get(target, key) {
      if (key === "measureText") return (text) => ({ width: text.length * 6 });
      return key in target ? target[key] : () => {};
    },
    set(target, key, value) {
      target[key] = value;
      return true;
    },
  },
);
const canvas = { width: 0, height: 0, getContext: () => context };
const figures = bindings.Session.figures().map(([id]) => id);
const session = new bindings.Session();
const example = session.addExample();
for (const f of figures) {
  try {
    session.draw(example, f, canvas, 640, 380, 2, false);
  } catch {}
}
session.removeExamples();
const id = session.addFile("run.csv", new Uint8Array(readFileSync(file)));
for (let r = 0; r < rounds; r++) {
  const ms = {};
  let total = 0;
  for (const f of figures) {
    const t0 = performance.now();
    try {
      session.draw(id, f, canvas, 640, 380, 2, false);
    } catch (e) {
      ms[f] = String(e);
      continue;
    }
    const dt = performance.now() - t0;
    total += dt;
    ms[f] = Math.round(dt);
  }
  console.log(JSON.stringify({ total_ms: Math.round(total), ...ms }));
}
