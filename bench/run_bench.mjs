// Driver of `make bench` (scripts/bench.sh builds and generates the runs,
// then calls this): times native, wasm-under-node and pandas+scipy on the
// same files, side by side, best of a few repetitions; checks that they
// agree; prints the table and writes it to bench/RESULTS.md.
//
//   node bench/run_bench.mjs --reps 3 --py-reps 2 [--no-python] \
//        --case LABEL:FILE[:P0] ...
//
// P0 (optional) is the pandas+scipy script's hand-made guess
// "b0,b1,b2,b3,alpha" for a run that does not look like the paper's.
import { spawnSync } from "node:child_process";
import { existsSync, readFileSync, readdirSync, statSync, writeFileSync } from "node:fs";
import { cpus, totalmem } from "node:os";

const args = process.argv.slice(2);
let reps = 3;
let pyReps = 2;
let python = true;
let out = "bench/RESULTS.md";
const cases = [];
// The baseline build (scripts/bench.sh builds it from a git ref into
// target/bench-baseline/): its CLI and stage_times example, timed beside
// this tree's, interleaved repetition by repetition.
let baselineDir = null;
let baselineLabel = "baseline";
let campaignDir = null;
let thermalFile = null;
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === "--reps") reps = Number(args[++i]);
  else if (a === "--py-reps") pyReps = Number(args[++i]);
  else if (a === "--no-python") python = false;
  else if (a === "--out") out = args[++i];
  else if (a === "--baseline-dir") baselineDir = args[++i];
  else if (a === "--baseline-label") baselineLabel = args[++i];
  else if (a === "--campaign-dir") campaignDir = args[++i];
  else if (a === "--thermal-file") thermalFile = args[++i];
  else if (a === "--case") {
    const [label, file, p0] = args[++i].split(":");
    cases.push({ label, file, p0 });
  } else throw new Error(`unknown argument ${a}`);
}

const CLI = "target/release/rlg-sfc";
const haveTime = existsSync("/usr/bin/time");
const lines = [];
const say = (s = "") => {
  console.log(s);
  lines.push(s);
};
const now = () => Number(process.hrtime.bigint()) / 1e9;
const sh = (cmd) => spawnSync("sh", ["-c", cmd], { encoding: "utf8" }).stdout.trim();

/** Runs a command, returning {seconds, stdout, stderr, status, maxRssKb}. */
function run(cmd, argv, env = {}) {
  let full = [cmd, ...argv];
  let rssFile = null;
  if (haveTime) {
    full = ["/usr/bin/time", "-v", ...full];
  } else {
    // Peak RSS of the child from python's resource module.
    rssFile = `target/bench-rss-${process.pid}.txt`;
    full = [
      "python3",
      "-c",
      "import resource,subprocess,sys;r=subprocess.run(sys.argv[2:]);open(sys.argv[1],'w').write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss));sys.exit(r.returncode)",
      rssFile,
      cmd,
      ...argv,
    ];
  }
  const t0 = now();
  const r = spawnSync(full[0], full.slice(1), { encoding: "utf8", maxBuffer: 1 << 30, env: { ...process.env, ...env } });
  const seconds = now() - t0;
  let maxRssKb = null;
  if (haveTime) {
    const m = /Maximum resident set size \(kbytes\): (\d+)/.exec(r.stderr ?? "");
    if (m) maxRssKb = Number(m[1]);
  } else if (rssFile && existsSync(rssFile)) {
    maxRssKb = Number(readFileSync(rssFile, "utf8"));
  }
  return { seconds, stdout: r.stdout ?? "", stderr: r.stderr ?? "", status: r.status, maxRssKb };
}

function best(n, f) {
  let b = null;
  for (let k = 0; k < n; k++) {
    const r = f();
    if (r.failed) return r;
    if (!b || r.seconds < b.seconds) b = { ...r, maxRssKb: Math.max(r.maxRssKb ?? 0, b?.maxRssKb ?? 0) };
  }
  return b;
}

function native(file, env = {}, cli = CLI) {
  return best(reps, () => {
    const r = run(cli, ["analyze", "--json", file], env);
    // Exit status 1 only flags warnings per run; the report is on stdout.
    let report;
    try {
      report = JSON.parse(r.stdout);
    } catch {
      return { failed: true, why: `native: no JSON (${r.stderr.slice(-300)})` };
    }
    const run0 = report.runs?.[0];
    if (!run0) return { failed: true, why: `native: no run in the report (${JSON.stringify(report.errors ?? "").slice(0, 300)})` };
    return { seconds: r.seconds, maxRssKb: r.maxRssKb, run: run0 };
  });
}

function wasm(file, flags = []) {
  return best(reps, () => {
    const r = run("node", ["bench/wasm_bench.mjs", file, ...flags]);
    if (r.status !== 0) return { failed: true, why: `wasm: ${r.stderr.slice(-400)}` };
    const j = JSON.parse(r.stdout.trim().split("\n").pop());
    // The analysis (read + Session + addFile + reportJson), not node's start
    // and the module's compilation (load_s, reported separately).
    return { seconds: j.analysis_s, processSeconds: r.seconds, loadSeconds: j.load_s, maxRssKb: j.max_rss_kb, wasmMemoryKb: j.wasm_memory_kb, baselineKb: j.baseline_rss_kb, alpha: j.alpha_per_s, j };
  });
}

function scipy(file, p0) {
  return best(pyReps, () => {
    const argv = ["bench/pandas_scipy.py", file, "--json"];
    if (p0) argv.push(`--p0=${p0}`);
    const r = run("python3", argv);
    if (r.status !== 0) return { failed: true, why: `pandas+scipy: ${r.stderr.slice(-400)}` };
    const j = JSON.parse(r.stdout.replace(/\bNaN\b/g, "null"));
    return { seconds: r.seconds, maxRssKb: r.maxRssKb, run: j };
  });
}

const pythonOk =
  python && spawnSync("python3", ["-c", "import numpy, pandas, scipy"], { encoding: "utf8" }).status === 0;

// ---------------------------------------------------------------- machine
const cpuModel = sh("grep -m1 'model name' /proc/cpuinfo | cut -d: -f2-").trim() || cpus()[0]?.model || "?";
const memGiB = (totalmem() / 2 ** 30).toFixed(1);
const versions = [
  sh("rustc --version"),
  `node ${process.version}`,
  pythonOk
    ? sh("python3 -c \"import sys,numpy,pandas,scipy;print('python',sys.version.split()[0],'numpy',numpy.__version__,'pandas',pandas.__version__,'scipy',scipy.__version__)\"")
    : "python3 with numpy+pandas+scipy: not importable (pandas+scipy column skipped)",
].join("; ");
const load = readFileSync("/proc/loadavg", "utf8").split(" ").slice(0, 3).join(" ");

say("# rlg-sfc benchmark (issue 5)");
say();
say(`Machine: ${sh("nproc")} cores (nproc), ${cpuModel}, ${memGiB} GiB memory; ${sh("uname -sr")}.`);
say(`Load average at start: ${load} (other builds on the machine make times noisy).`);
say(`Tools: ${versions}.`);
say(`Date: ${new Date().toISOString()}. Best of ${reps} (native, wasm) and ${pyReps} (pandas+scipy) repetitions; peak RSS is the largest of them${haveTime ? " (/usr/bin/time -v)" : " (python resource)"}.`);
say();
say("- native: `rlg-sfc analyze --json FILE` wall time of the whole process (read, both fits, uncertainties, report), on two threads where the work splits (src/parallel.rs); native 1 thread: the same with `RLG_SFC_THREADS=1`. The page's wasm has one thread.");
say("- wasm: bench/wasm_bench.mjs under node, the page's wasm as the page drives it: `new Session()`, the file in 1 MiB chunks through `uploadBegin`/`uploadChunk`/`uploadFinish`, `reportJson`; excludes node start-up and module compilation (shown as +load). A fresh module: every function starts in V8's baseline tier.");
say("- wasm after the example: the same, in a session that has first analysed the embedded example (untimed) and removes it when the file arrives, as the page's worker does: V8 moves a wasm function to its optimizing tier only after it has run for a while, so the page's first file finds most of the module optimized.");
say("- pandas+scipy: bench/pandas_scipy.py wall time of the whole process (imports ≈ 1 s included; its analysis alone in brackets): read_csv, Eq. 4, Θ, `curve_fit` of both models from a hand-made p0.");
say();

const results = [];
for (const c of cases) {
  const bytes = statSync(c.file).size;
  process.stderr.write(`bench: ${c.label} (${c.file}, ${(bytes / 1e6).toFixed(1)} MB)…\n`);
  const n = native(c.file);
  const b = baselineDir ? native(c.file, {}, `${baselineDir}/rlg-sfc`) : null;
  const n1 = native(c.file, { RLG_SFC_THREADS: "1" });
  const w = wasm(c.file);
  const wp = wasm(c.file, ["--after-example"]);
  const p = pythonOk ? scipy(c.file, c.p0) : null;
  results.push({ c, bytes, n, b, n1, w, wp, p });
}

const f = (x, d = 3) => (x == null || Number.isNaN(x) ? "—" : x.toFixed(d));
const ratio = (a, b) => (a == null || b == null ? "—" : (a / b).toFixed(1) + "×");
say("| run | revolutions | file MB | native s | baseline s | native/baseline | native 1 thread s | wasm s (+load) | wasm/native (/1 thread) | wasm after the example s | its wasm/native (/1 thread) | pandas+scipy s (analysis) | scipy/native | native peak RSS (× file) | wasm node peak RSS (× file; above node's own) | wasm linear memory (× file) |");
say("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
for (const { c, bytes, n, b, n1, w, wp, p } of results) {
  const bs = !b || b.failed ? null : b.seconds;
  const mbFile = bytes / 1e6;
  const revs = n.run?.revolutions ?? "?";
  const ns = n.failed ? null : n.seconds;
  const ws = w.failed ? null : w.seconds;
  const n1s = n1.failed ? null : n1.seconds;
  const wps = wp.failed ? null : wp.seconds;
  const ps = !p || p.failed ? null : p.seconds;
  const pa = !p || p.failed ? null : p.run.timing_s.analysis_total;
  const nr = n.failed ? "—" : `${(n.maxRssKb / 1024).toFixed(0)} MB (${((n.maxRssKb * 1024) / bytes).toFixed(2)}×)`;
  const wr = w.failed
    ? "—"
    : `${(w.maxRssKb / 1024).toFixed(0)} MB (${((w.maxRssKb * 1024) / bytes).toFixed(2)}×; ${(((w.maxRssKb - w.baselineKb) * 1024) / bytes).toFixed(2)}×)`;
  const wm = w.failed || w.wasmMemoryKb == null ? "—" : `${(w.wasmMemoryKb / 1024).toFixed(0)} MB (${((w.wasmMemoryKb * 1024) / bytes).toFixed(2)}×)`;
  say(
    `| ${c.label} | ${revs} | ${mbFile.toFixed(1)} | ${f(ns)} | ${f(bs)} | ${bs ? (ns / bs).toFixed(2) + "×" : "—"} | ${f(n1s)} | ${f(ws)} (+${f(w.loadSeconds, 3)}) | ${ratio(ws, ns)} (${ratio(ws, n1s)}) | ${f(wps)} | ${ratio(wps, ns)} (${ratio(wps, n1s)}) | ${p ? (p.failed ? "failed" : `${f(ps, 2)} (${f(pa, 2)})`) : "skipped"} | ${ratio(ps, ns)} | ${nr} | ${wr} | ${wm} |`,
  );
}
say();

// ---------------------------------------------------------------- agreement
say("Agreement (4-term α; 3-term α; RMS of the 4-term fit). rlg-sfc's fit status is shown: a fit whose α ended at the edge of the searched time-constant range is not comparable with a local curve_fit minimum.");
say();
say("| run | native α4 (status) | wasm α4 | \\|wasm−native\\|/native | scipy α4 | \\|scipy−native\\|/native | native α3 | scipy α3 | RMS4 native / scipy (arcsec) | verdict | scipy notes |");
say("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|");
let allAgree = true;
for (const { c, n, w, p } of results) {
  if (n.failed) {
    say(`| ${c.label} | ${n.why} | | | | | | | | |`);
    allAgree = false;
    continue;
  }
  const a4 = n.run.fit4.alpha_per_s;
  const a3 = n.run.fit3.alpha_per_s;
  const wa = w.failed ? null : w.alpha;
  const rw = wa == null ? null : Math.abs(wa - a4) / Math.abs(a4);
  const pr = p && !p.failed ? p.run : null;
  const pa4 = pr?.fit4.alpha_per_s ?? null;
  const pa3 = pr?.fit3.alpha_per_s ?? null;
  const rp = pa4 == null ? null : Math.abs(pa4 - a4) / Math.abs(a4);
  const e = (x) => (x == null ? "—" : x.toExponential(6));
  const e1 = (x) => (x == null ? "—" : x.toExponential(1));
  const notes = !p ? "skipped" : p.failed ? p.why.replace(/\|/g, "/").replace(/\n/g, " ").slice(0, 160) : Object.entries(pr.failures ?? {}).map(([k, v]) => `${k} failed: ${String(v).slice(0, 90)}`).join("; ") || "converged";
  const wasmOk = rw != null && rw <= 1e-6;
  const scipyOk = rp == null || rp <= 1e-6;
  let verdict;
  if (!wasmOk) verdict = "wasm differs from native";
  else if (rp == null) verdict = "wasm = native (no scipy)";
  else if (scipyOk) verdict = "all three agree";
  else if (pr && n.run.fit4.rms_arcsec < pr.fit4.rms_arcsec)
    verdict = `scipy differs: rlg-sfc's global search found a lower RMS (${n.run.fit4.status}); curve_fit stopped in the local minimum near its p0`;
  else verdict = "scipy differs (and has the lower RMS)";
  if (!wasmOk || !scipyOk) allAgree = false;
  say(
    `| ${c.label} | ${e(a4)} (${n.run.fit4.status}) | ${e(wa)} | ${e1(rw)} | ${e(pa4)} | ${e1(rp)} | ${e(a3)} | ${e(pa3)} | ${f(n.run.fit4.rms_arcsec, 4)} / ${pr ? f(pr.fit4.rms_arcsec, 4) : "—"} | ${verdict} | ${notes} |`,
  );
}
say();
say(allAgree ? "All three agree on α to ≤ 1e-6 relative." : "NOT all three agree on α to 1e-6 relative on every run: see the verdict column.");
say();
if (baselineDir) baselineTables();
say("Goals (issue 5): CLI ≥ 50× faster than pandas+scipy on 1M revolutions; wasm within 2× of native; peak memory well under 3× the file size.");

// ---------------------------------------------------------------- baseline
// Each capability and each stage timed for this tree and the baseline build
// in the same sitting, their runs interleaved, best of `reps`: the ratio
// gives a regression its address. A capability the baseline lacks is "—".
function baselineTables() {
  const both = (argv, env = {}) => {
    let cur = null;
    let base = null;
    for (let k = 0; k < reps; k++) {
      for (const [cli, keep] of [[CLI, (r) => (cur = !cur || r.seconds < cur.seconds ? r : cur)], [`${baselineDir}/rlg-sfc`, (r) => (base = !base || r.seconds < base.seconds ? r : base)]]) {
        const r = run(cli, argv(), env);
        keep({ seconds: r.seconds, ok: r.status === 0 || (r.status === 1 && r.stdout.length > 0) });
      }
    }
    return { cur: cur.ok ? cur.seconds : null, base: base.ok ? base.seconds : null };
  };
  const caps = [];
  const big = cases.find((c) => /1M paper/.test(c.label)) ?? cases[cases.length - 1];
  const small = cases[0];
  caps.push([`analyze --json, ${small.label}`, both(() => ["analyze", "--json", small.file])]);
  caps.push([`analyze --json, ${big.label}`, both(() => ["analyze", "--json", big.file])]);
  caps.push([`analyze --json --estimator ml, ${big.label}`, both(() => ["analyze", "--json", "--estimator", "ml", big.file])]);
  if (thermalFile) caps.push(["analyze --json, a thermal run (temperature column)", both(() => ["analyze", "--json", thermalFile])]);
  caps.push([`plot (SVG figures), ${small.label}`, both(() => ["plot", "--out-dir", `target/bench-plot-${process.pid}`, small.file])]);
  if (campaignDir) {
    const files = readdirSync(campaignDir).filter((f) => f.endsWith(".csv") && f !== "manifest.csv").map((f) => `${campaignDir}/${f}`);
    const manifest = `${campaignDir}/manifest.csv`;
    caps.push([`campaign --json, ${files.length} runs, both cores`, both(() => ["campaign", "--json", "--manifest", manifest, ...files])]);
    caps.push([`campaign --json, ${files.length} runs, RLG_SFC_THREADS=1`, both(() => ["campaign", "--json", "--manifest", manifest, ...files], { RLG_SFC_THREADS: "1" })]);
  }
  say(`## Against the baseline build (${baselineLabel})`);
  say();
  say(`Both builds in this sitting, their runs interleaved, best of ${reps}; wall time of the whole process. "—": the baseline cannot do it.`);
  say();
  say("| capability | baseline s | this tree s | this tree / baseline |");
  say("|---|---:|---:|---:|");
  for (const [label, t] of caps) say(`| ${label} | ${f(t.base)} | ${f(t.cur)} | ${t.base && t.cur ? (t.cur / t.base).toFixed(2) + "×" : "—"} |`);
  say();
  const stagesOf = (bin, file) => {
    if (!existsSync(bin)) return null;
    const r = run(bin, [file]);
    if (r.status !== 0) return null;
    return new Map([...r.stdout.matchAll(/^(.+?)\s+([\d.]+) ms$/gm)].map((m) => [m[1].trim(), Number(m[2])]));
  };
  const bestStages = (bin, file) => {
    let bestMap = null;
    for (let k = 0; k < reps; k++) {
      const m = stagesOf(bin, file);
      if (!m) return null;
      bestMap = bestMap ? new Map([...bestMap].map(([k2, v]) => [k2, Math.min(v, m.get(k2) ?? v)])) : m;
    }
    return bestMap;
  };
  for (const c of [small, big]) {
    const cur = bestStages("target/release/examples/stage_times", c.file);
    const base = bestStages(`${baselineDir}/stage_times`, c.file);
    if (!cur) continue;
    say(`Stages of one analysis, ${c.label} (examples/stage_times.rs of each build, ms, best of ${reps}; indented stages are parts of "analyze (all)", timed again on their own):`);
    say();
    say("| stage | baseline ms | this tree ms | this tree / baseline |");
    say("|---|---:|---:|---:|");
    for (const [stage, ms] of cur) {
      const b0 = base?.get(stage);
      say(`| ${stage} | ${b0 == null ? "—" : b0.toFixed(1)} | ${ms.toFixed(1)} | ${b0 ? (ms / b0).toFixed(2) + "×" : "—"} |`);
    }
    say();
  }
}

writeFileSync(out, lines.join("\n") + "\n");
process.stderr.write(`bench: wrote ${out}\n`);
