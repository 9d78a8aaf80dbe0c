#!/usr/bin/env bash
# make bench — native CLI vs the page's wasm under node vs the engineer's
# pandas + scipy script vs a baseline build of rlg-sfc (below), on the same
# simulated runs, side by side on this machine: per run, per capability and
# per stage. Prints the tables and writes bench/RESULTS.md.
#
#   scripts/bench.sh            (BENCH_REPS=3, BENCH_PY_REPS=2 by default)
#   BENCH_REPS=5 BENCH_PY_REPS=1 scripts/bench.sh
#   BENCH_NO_PYTHON=1 scripts/bench.sh   skip pandas+scipy even if importable
#
# Runs (target/bench-data/, made by the core's simulator, seed 1):
#   run_20000.csv        rlg-sfc simulate --revolutions 20000     (paper-like, ≈ 8 h)
#   run_1000000.csv      rlg-sfc simulate --revolutions 1000000   (paper-like terms over 17 days:
#                        the 1-hour thermal transient is swamped by the angle random walk, the
#                        least-squares α is at the edge of the search range, no LM runs)
#   stretched_1000000.csv  the paper-like run stretched in time to 1M revolutions (α and ΔSFC1
#                        divided by 1e6/19615), written by rlg_sfc::simulate through
#                        `cargo run --release --example varpro_compare -- --write-stretched`:
#                        α is identifiable, so both fits iterate on all points.
# Needs: cargo, the wasm32 target and wasm-bindgen-cli (scripts/setup.sh build), node.
# Never installs Python packages: without numpy+pandas+scipy the pandas+scipy column is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/baseline.sh

reps="${BENCH_REPS:-3}"

# scripts/bench.sh campaign — only the campaign case: a 200-run campaign's
# Parquet (and JSON) against analysing the same 200 files with analyze --json.
if [ "${1:-}" = "campaign" ]; then
  cargo build --release
  cli=target/release/rlg-sfc
  dir=target/bench-data/campaign
  if [ "$(ls "$dir"/SIM-*.csv 2>/dev/null | wc -l)" -lt 200 ]; then
    rm -rf "$dir"
    "$cli" simulate --campaign "$dir" --gyros 9 --seed 1 # 216 runs of 1 h (1000–4000 revolutions)
  fi
  mapfile -t files < <(ls "$dir"/SIM-*.csv | head -200)
  out=target/bench-data/campaign.parquet
  median() { sort -n | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
  time_of() { # median wall seconds of "$@" over $reps runs
    for _ in $(seq "$reps"); do
      local t0 t1
      t0=$(date +%s.%N); "$@" > /dev/null 2>&1 || true; t1=$(date +%s.%N)
      echo "$t1 - $t0" | bc -l
    done | median
  }
  base=$(time_of "$cli" analyze --json "${files[@]}")
  camp_json=$(time_of "$cli" campaign --json "${files[@]}")
  camp_parquet=$(time_of "$cli" campaign --parquet "$out" "${files[@]}")
  analyze_parquet=$(time_of "$cli" analyze --json --parquet "$out.analyze" "${files[@]}")
  size=$(stat -c %s "$out")
  {
    echo "| 200 runs of 1 h ($(du -sh "$dir" | cut -f1) of CSV), median of $reps | wall s | ratio to analyze --json |"
    echo "|---|---|---|"
    printf '| analyze --json (baseline) | %.2f | 1.00 |\n' "$base"
    printf '| analyze --json --parquet | %.2f | %.2f |\n' "$analyze_parquet" "$(echo "$analyze_parquet / $base" | bc -l)"
    printf '| campaign --json | %.2f | %.2f |\n' "$camp_json" "$(echo "$camp_json / $base" | bc -l)"
    printf '| campaign --parquet | %.2f | %.2f |\n' "$camp_parquet" "$(echo "$camp_parquet / $base" | bc -l)"
    echo
    echo "Parquet file: $size bytes for 200 rows."
  } | tee bench/CAMPAIGN.md
  exit 0
fi
py_reps="${BENCH_PY_REPS:-2}"
data=target/bench-data
mkdir -p "$data"

command -v node >/dev/null || { echo "bench: node is needed for the wasm timing" >&2; exit 1; }
if [ ! -x node_modules/.bin/wasm-opt ] || ! command -v wasm-bindgen >/dev/null || ! rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
  scripts/setup.sh build
fi

echo "bench: building the CLI (release) and the wasm (profile wasm, as the page)" >&2
cargo build --release
cargo build --lib --target wasm32-unknown-unknown --profile wasm
rm -rf target/bench-node
wasm-bindgen --target nodejs --out-dir target/bench-node target/wasm32-unknown-unknown/wasm/rlg_sfc.wasm
scripts/wasm_opt.sh target/bench-node/rlg_sfc_bg.wasm
# The crate's package.json says "type": "module"; the nodejs bindings are CommonJS.
echo '{ "type": "commonjs" }' > target/bench-node/package.json

cli=target/release/rlg-sfc
echo "bench: generating runs in $data" >&2
[ -s "$data/run_20000.csv" ] || "$cli" simulate --revolutions 20000 --seed 1 -o "$data/run_20000.csv"
[ -s "$data/run_1000000.csv" ] || "$cli" simulate --revolutions 1000000 --seed 1 -o "$data/run_1000000.csv"
stretched=()
if [ -s "$data/stretched_1000000.csv" ] ||
   { cargo build --release --example varpro_compare &&
     target/release/examples/varpro_compare --write-stretched 1000000 "$data/stretched_1000000.csv"; }; then
  # The engineer's hand-made guess for this run (b0,b1,b2,b3,alpha), read off its curve.
  stretched=(--case "1M stretched (α identifiable):$data/stretched_1000000.csv:-7800,-0.0128,1.2e-8,7800,1e-5")
else
  echo "bench: could not build the example that writes the stretched run; skipping it" >&2
fi

# The baseline build, timed beside this tree: BENCH_BASE=<git ref>, or the
# last tag, or (on a branch) its merge base with main, or the reference
# build named in bench/BASELINE. Built from `git archive` of the ref into
# target/bench-baseline/ (its own target directory, kept between runs).
# BENCH_BASE=none skips it.
baseline_flags=()
base_ref="${BENCH_BASE:-$(git describe --tags --abbrev=0 2>/dev/null || true)}"
if [ -z "$base_ref" ]; then
  if git rev-parse -q --verify main >/dev/null && [ "$(git rev-parse HEAD)" != "$(git rev-parse main)" ]; then
    base_ref=$(git merge-base HEAD main)
  else
    base_ref=$(awk 'NR == 1 { print $1 }' bench/BASELINE)
  fi
fi
if [ "$base_ref" != none ]; then
  base_sha=$(git rev-parse --short "$base_ref^{commit}")
  base_root=target/bench-baseline
  base_src=$(baseline_source "$base_sha" "$base_root")
  echo "bench: building the baseline $base_ref ($base_sha) in $base_src" >&2
  cargo build --release --manifest-path "$base_src/Cargo.toml" --target-dir "$base_root/target" --bin rlg-sfc
  cargo build --release --manifest-path "$base_src/Cargo.toml" --target-dir "$base_root/target" --example stage_times 2>/dev/null ||
    echo "bench: the baseline has no stage_times example that builds: its stage column stays empty" >&2
  base_bin="$base_root/bin-$base_sha"
  mkdir -p "$base_bin"
  cp "$base_root/target/release/rlg-sfc" "$base_bin/"
  [ -x "$base_root/target/release/examples/stage_times" ] && cp "$base_root/target/release/examples/stage_times" "$base_bin/"
  baseline_flags=(--baseline-dir "$base_bin" --baseline-label "$base_ref ($base_sha)")
fi
cargo build --release --example stage_times
[ -s "$data/thermal_warm.csv" ] || "$cli" simulate --thermal warm --seed 1 -o "$data/thermal_warm.csv"
if [ ! -s "$data/campaign24/manifest.csv" ]; then
  rm -rf "$data/campaign24"
  "$cli" simulate --campaign "$data/campaign24" --gyros 1 --seed 1 # 24 runs of one gyro
fi

py_flag=()
if [ -n "${BENCH_NO_PYTHON:-}" ]; then
  py_flag=(--no-python)
elif ! python3 -c "import numpy, pandas, scipy" 2>/dev/null; then
  echo "bench: python3 with numpy, pandas and scipy is not importable: skipping the pandas+scipy column (not installing anything)" >&2
  py_flag=(--no-python)
fi

node bench/run_bench.mjs --reps "$reps" --py-reps "$py_reps" "${py_flag[@]}" --out bench/RESULTS.md \
  "${baseline_flags[@]}" --thermal-file "$data/thermal_warm.csv" --campaign-dir "$data/campaign24" \
  --case "20k paper-like:$data/run_20000.csv" \
  --case "1M paper-like:$data/run_1000000.csv" \
  "${stretched[@]}"

# The page itself (bench/page_bench.mjs): this tree's dist/ in headless
# Chromium, appended to RESULTS.md. Needs /usr/bin/chromium and
# playwright-core (scripts/setup.sh test); BENCH_NO_PAGE=1 skips it.
if [ -z "${BENCH_NO_PAGE:-}" ] && [ -x /usr/bin/chromium ] && [ -d node_modules/playwright-core ]; then
  echo "bench: building the page (scripts/build.sh) and timing it in Chromium" >&2
  scripts/build.sh >&2
  page=$(node bench/page_bench.mjs dist "$data/run_1000000.csv" "${BENCH_PAGE_REPS:-5}")
  single=$(stat -c %s dist/rlg-sfc.html)
  node -e '
    const p = JSON.parse(process.argv[1]);
    const single = Number(process.argv[2]);
    const row = (what, v, goal) => `| ${what} | ${v} | ${goal} |`;
    console.log([
      "",
      `## The page (bench/page_bench.mjs, headless Chromium, best of ${p.reps}, each in a fresh context)`,
      "",
      "| what | this tree | goal |",
      "|---|---:|---:|",
      row("navigation → ready with its example analysed and shown", `${p.bestReadyMs} ms (${p.readyMs.join(", ")})`, "≤ 500 ms"),
      row("1M-revolution file handed over → its run shown", `${p.bestShownMs} ms (${p.shownMs.join(", ")})`, "≤ 1000 ms"),
      row("bytes fetched on navigation, gzipped", `${(p.firstLoadGzipBytes / 1000).toFixed(0)} KB`, "≤ 450 KB"),
      row("the single offline file", `${(single / 1e6).toFixed(2)} MB`, "≤ 1.3 MB"),
      "",
      "The benchmark builds only this tree'"'"'s page. For comparison, the build of 2026-12-16 (bench/BASELINE) was timed on this machine at 0.39–0.56 s from navigation to its example listed and 1.15–1.66 s for the 1M file, with 346 KB gzipped on navigation and a 1.1 MB single file.",
    ].join("\n"));
  ' "$page" "$single" | tee -a bench/RESULTS.md
fi
