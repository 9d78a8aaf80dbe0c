// The engine's reading of a file in chunks with and without its SHA-256
// (bench/README.md, item 25): `uploadBegin` (hashed in the wasm module) and
// `uploadBeginUnhashed` (the page's WebCrypto takes the hash), each followed
// by the file in 1 MiB chunks and `uploadCancel`, interleaved, in one
// process warmed by the example.
//
//   node bench/upload_hash_ab.mjs RUN.csv [--pkg target/bench-node] [--reps 6]
import { readFileSync } from "node:fs";
import { createRequire } from "node:module";
import { resolve } from "node:path";
import { performance } from "node:perf_hooks";

const args = process.argv.slice(2);
let file = null;
let pkg = "target/bench-node";
let reps = 6;
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--pkg") pkg = args[++i];
  else if (args[i] === "--reps") reps = Number(args[++i]);
  else file = args[i];
}
if (!file) {
  console.error("usage: node bench/upload_hash_ab.mjs RUN.csv [--pkg DIR] [--reps N]");
  process.exit(2);
}
const require = createRequire(import.meta.url);
const bindings = require(resolve(pkg, "rlg_sfc.js"));
const bytes = new Uint8Array(readFileSync(file));
const session = new bindings.Session();
session.addExample();
const readMs = (hashedHere) => {
  const t = performance.now();
  if (hashedHere) session.uploadBegin("run.csv", bytes.length);
  else session.uploadBeginUnhashed("run.csv", bytes.length);
  for (let at = 0; at < bytes.length; at += 1 << 20) {
    session.uploadChunk(bytes.subarray(at, Math.min(at + (1 << 20), bytes.length)));
  }
  session.uploadCancel();
  return performance.now() - t;
};
const ms = { hashed_in_engine: [], unhashed: [] };
for (let k = 0; k < reps; k++) {
  ms.hashed_in_engine.push(Math.round(readMs(true)));
  ms.unhashed.push(Math.round(readMs(false)));
}
console.log(JSON.stringify({ file, bytes: bytes.length, ms }));
