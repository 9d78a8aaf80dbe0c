#!/usr/bin/env bash
# Every output of `rlg-sfc analyze` the same, byte for byte, as a baseline
# build's: for a change that must not change behaviour (a redesign, a
# speed-up that keeps the numbers).
#
#   scripts/same-outputs.sh            the working tree against HEAD
#   SAME_BASE=<git ref> scripts/same-outputs.sh
#
# Inputs: every CSV and text fixture under tests/fixtures (the broken ones
# too) and the hostile runs of scripts/hostile_runs.py, each analysed with
# the JSON and the text output, with K_n, both estimators, latitude and
# lock-in, and seven column mappings; then the page's views of all of them
# (examples/session_views.rs). The report's `created_utc` line is left
# out. Prints each input and arguments whose output differs; exits 1 if any
# does.
set -euo pipefail
cd "$(dirname "$0")/.."
base_ref="${SAME_BASE:-HEAD}"
base_sha=$(git rev-parse --short "$base_ref^{commit}")
root=target/same-outputs
. scripts/baseline.sh
base_src=$(baseline_source "$base_sha" "$root")
echo "same-outputs: building the baseline $base_ref ($base_sha)" >&2
cargo build --release --manifest-path "$base_src/Cargo.toml" --target-dir "$root/target" --bin rlg-sfc
cargo build --release --bin rlg-sfc
base="$root/target/release/rlg-sfc"
this=target/release/rlg-sfc
runs="$root/hostile"
if [ ! -s "$runs/mix00.csv" ]; then
  "$this" simulate --revolutions 3000 --seed 5 -o "$root/sim.csv"
  python3 scripts/hostile_runs.py "$root/sim.csv" "$runs"
fi
inputs=$( (find tests/fixtures -name '*.csv' -o -name '*.txt' | grep -v -e expected -e README; find "$runs" -name '*.csv') | sort)
argument_sets=(
  "--json" "" "--kn 2.1442501069 --json --estimator ml"
  "--json --latitude-deg 45 --lock-in-deg-h 300 --theta-deg 2" "--latitude-deg -80 --lock-in-deg-h 1e7"
  "--json --count-col 3 --period-col 2" "--json --time-col 1 --rate-col 2" "--json --temperature-col 4"
  "--json --count-col 2 --period-col 2" "--json --rate-col 9" "--json --time-col 1 --count-col 2"
  "--json --period-col 1 --rate-col 3 --temperature-col 2"
)
output_of() { # BIN ARGS FILE
  local out rc
  # shellcheck disable=SC2086
  out=$(timeout 60 "$1" analyze $2 "$3" 2>&1) && rc=0 || rc=$?
  printf '%s\nexit %s\n' "$out" "$rc" | grep -v created_utc
}
compared=0 differ=0
for f in $inputs; do
  for args in "${argument_sets[@]}"; do
    compared=$((compared + 1))
    if ! cmp -s <(output_of "$base" "$args" "$f") <(output_of "$this" "$args" "$f"); then
      differ=$((differ + 1))
      echo "differs: $f [$args]"
    fi
  done
done
# The page's views of the same inputs (examples/session_views.rs, given to
# a baseline that predates it), all files in one session.
cp -n examples/session_views.rs "$base_src/examples/" 2>/dev/null || true
cargo build --release --manifest-path "$base_src/Cargo.toml" --target-dir "$root/target" --example session_views
cargo build --release --example session_views
# shellcheck disable=SC2086
if ! cmp -s <("$root/target/release/examples/session_views" $inputs 2>&1) \
  <(target/release/examples/session_views $inputs 2>&1); then
  differ=$((differ + 1))
  echo "differs: the page's views (examples/session_views)"
fi
compared=$((compared + 1))
echo "same-outputs: $compared outputs compared with $base_ref ($base_sha), $differ differ"
[ "$differ" -eq 0 ]
