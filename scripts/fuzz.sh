#!/usr/bin/env bash
# Fuzz rlg-sfc with cargo-fuzz (libFuzzer); see docs/FUZZING.md.
#
#   scripts/fuzz.sh                 # 300 s per target: ingest, analyze, structured
#   scripts/fuzz.sh 1200 analyze    # 20 min of one target
#   scripts/fuzz.sh replay          # run every target once over the seeds and the
#                                   # regression inputs tests/fixtures/broken/*/input.*
#                                   # (structured: tests/fixtures/broken/*/structured.bin;
#                                   # model: also tests/fixtures/broken/*/model.json)
#
# Only the stable toolchain is needed: RUSTC_BOOTSTRAP=1 lets cargo-fuzz pass
# its nightly-only flags. The build has debug assertions and overflow checks
# (-a) and no sanitizer by default: rlg-sfc has no `unsafe`, and ASan cost 3x
# in speed; FUZZ_SANITIZER=address turns it on. One fuzzer at a time, one job, one worker
# (the machine is shared). Crashes go to fuzz/artifacts/<target>/; turn each
# into a fixture tests/fixtures/broken/fuzz-<name>/ (see docs/FUZZING.md).
set -euo pipefail

cd "$(dirname "$0")/../fuzz"
export RUSTC_BOOTSTRAP=1
SAN="${FUZZ_SANITIZER:-none}"
FLAGS=(-s "$SAN" -a)
ALL_TARGETS=(ingest analyze structured model reader settings manifest outputs)

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "cargo-fuzz is missing: cargo install cargo-fuzz" >&2
    exit 1
fi

mode="${1:-300}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${ALL_TARGETS[@]}")

cargo fuzz build "${FLAGS[@]}"

if [ "$mode" = replay ]; then
    shopt -s nullglob
    fail=0
    for t in "${targets[@]}"; do
        if [ "$t" = structured ]; then
            # The structured target's own inputs (arbitrary-crate bytes).
            inputs=(../tests/fixtures/broken/*/structured.bin)
        elif [ "$t" = manifest ]; then
            inputs=(seeds/manifest/* ../tests/fixtures/broken/*/input.*)
        elif [ "$t" = model ]; then
            # Model files as well as the run inputs.
            inputs=(../tests/fixtures/broken/*/model.json ../tests/fixtures/broken/*/input.* seeds/csv/*)
        else
            inputs=(../tests/fixtures/broken/*/input.* seeds/csv/*)
        fi
        [ ${#inputs[@]} -eq 0 ] && continue
        echo "== replay $t: ${#inputs[@]} inputs"
        # Given files, libFuzzer runs each once and stops at the first crash.
        if ! cargo fuzz run "${FLAGS[@]}" "$t" "${inputs[@]}" -- -timeout=10 -rss_limit_mb=2048 \
            >"replay-$t.log" 2>&1; then
            grep -E "Running:|panicked|SUMMARY" "replay-$t.log" | tail -5
            echo "!! $t: see fuzz/replay-$t.log" >&2
            fail=1
        else
            rm -f "replay-$t.log"
        fi
    done
    [ $fail -eq 0 ] || exit 1
    echo "replay: no crash, no hang"
    exit 0
fi

seconds="$mode"
mkdir -p logs
found=0
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t"
    seeds=seeds/csv
    [ "$t" = structured ] && seeds=seeds/structured && mkdir -p "$seeds"
    [ "$t" = model ] && seeds=seeds/model
    [ "$t" = manifest ] && seeds=seeds/manifest
    echo "== $t for ${seconds}s"
    log="logs/$t-$(date +%Y%m%dT%H%M%S).log"
    # -jobs=1 runs the fuzzer in a child whose output goes to fuzz-0.log.
    status=0
    cargo fuzz run "${FLAGS[@]}" "$t" "corpus/$t" "$seeds" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=16384 \
        -print_final_stats=1 -jobs=1 -workers=1 >"$log.driver" 2>&1 || status=$?
    [ -f fuzz-0.log ] && mv fuzz-0.log "$log"
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb|SUMMARY|panicked|Test unit written" \
        "$log" || true
    if [ "$status" -ne 0 ] || grep -q "Test unit written" "$log" 2>/dev/null; then
        echo "!! $t found a crash, timeout or OOM; see fuzz/$log and fuzz/artifacts/$t/" >&2
        found=1
    fi
done
exit $found
