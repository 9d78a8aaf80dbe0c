#!/usr/bin/env bash
# Builds the static site into dist/: index.html, www/ (script, styles) and
# www/pkg/ (the wasm module and its generated bindings).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh build

cargo build --lib --target wasm32-unknown-unknown --profile wasm
rm -rf www/pkg
wasm-bindgen --target web --no-typescript --out-dir www/pkg target/wasm32-unknown-unknown/wasm/rlg_sfc.wasm
scripts/wasm_opt.sh www/pkg/rlg_sfc_bg.wasm

rm -rf dist
mkdir -p dist/www/pkg
cp index.html dist/
cp www/app.js www/engine.js www/protocol.js www/worker.js www/campaign.js www/campaign_worker.js www/style.css dist/www/
cp www/pkg/rlg_sfc.js www/pkg/rlg_sfc_bg.wasm dist/www/pkg/
python3 scripts/single_file.py
raw=$(du -cb --exclude=rlg-sfc.html dist | tail -1 | cut -f1)
gz=$(find dist -type f ! -name rlg-sfc.html -exec gzip -9 -c {} \; | wc -c)
echo "build: dist/ is $raw bytes ($gz bytes gzipped) besides the single file; wasm $(stat -c %s dist/www/pkg/rlg_sfc_bg.wasm) bytes"
