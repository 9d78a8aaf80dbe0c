#!/usr/bin/env bash
# Installs what rlg-sfc needs on a fresh Debian machine; skips what is there.
#   scripts/setup.sh build   wasm32 target, wasm-bindgen-cli (the version in Cargo.lock), npm packages
#   scripts/setup.sh test    the above, plus Debian chromium + chromium-driver for browser tests
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-build}"

if ! rustup target list --installed | grep -qx wasm32-unknown-unknown; then
  rustup target add wasm32-unknown-unknown
fi

# wasm-bindgen-cli must match the wasm-bindgen crate in Cargo.lock exactly.
want=$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
have=$(wasm-bindgen --version 2>/dev/null | awk '{print $2}' || true)
if [ "$have" != "$want" ]; then
  echo "setup: installing wasm-bindgen-cli $want (found '${have:-none}'), about 2 minutes"
  # --locked fails here (a locked dependency is missing from the registry index).
  cargo install wasm-bindgen-cli --version "$want" --no-default-features
fi

if [ ! -x node_modules/.bin/wasm-opt ] || [ ! -d node_modules/playwright-core ] || [ ! -d node_modules/axe-core ]; then
  npm ci --no-audit --no-fund
fi

if [ "$what" = "test" ]; then
  # pyarrow: the independent Parquet reader of tests/campaign.rs; duckdb: the query in docs/CAMPAIGNS.md.
  if ! python3 -c "import pyarrow, duckdb" 2>/dev/null; then
    echo "setup: installing pyarrow and duckdb (pip)"
    python3 -m pip install --quiet pyarrow duckdb 2>/dev/null \
      || python3 -m pip install --quiet --break-system-packages pyarrow duckdb
  fi
  if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    sudo_cmd=""
    [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
    export DEBIAN_FRONTEND=noninteractive
    $sudo_cmd apt-get install -y chromium chromium-driver || { $sudo_cmd apt-get update && $sudo_cmd apt-get install -y chromium chromium-driver; }
  fi
fi
