#!/usr/bin/env bash
# Every test of rlg-sfc, from a fresh machine:
#   1. native unit, integration and doc tests (cargo test);
#   2. the wasm bindings in headless Chromium (wasm-bindgen-test);
#   3. the end-to-end test of the built page in Chromium (playwright-core).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh test

echo "== native tests"
cargo test --profile test-release

echo "== wasm tests in headless Chromium"
CHROMEDRIVER="$(command -v chromedriver)" cargo test --target wasm32-unknown-unknown --release --test web

echo "== end-to-end test of the built page"
cargo build --release
scripts/build.sh
node tests/e2e/e2e.mjs
