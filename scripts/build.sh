#!/usr/bin/env bash
# Builds the static site into dist/: index.html, www/ (script, styles) and
# www/pkg/ (the wasm module and its generated bindings).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh build

# Two modules from the one crate: the run view's (loaded with the page) and
# the campaign's (feature `campaign`: the run view's code, the campaign and
# the Parquet writer; loaded by the campaign worker when a campaign starts).
wasm=target/wasm32-unknown-unknown/wasm
rm -rf www/pkg
cargo build --lib --target wasm32-unknown-unknown --profile wasm --features campaign
cp $wasm/rlg_sfc.wasm $wasm/rlg_sfc_campaign.wasm
wasm-bindgen --target web --no-typescript --out-dir www/pkg $wasm/rlg_sfc_campaign.wasm
cargo build --lib --target wasm32-unknown-unknown --profile wasm
wasm-bindgen --target web --no-typescript --out-dir www/pkg $wasm/rlg_sfc.wasm
scripts/wasm_opt.sh www/pkg/rlg_sfc_bg.wasm
scripts/wasm_opt.sh www/pkg/rlg_sfc_campaign_bg.wasm

rm -rf dist
mkdir -p dist/www/pkg
cp index.html dist/
cp www/app.js www/engine.js www/protocol.js www/worker.js www/campaign.js www/campaign_worker.js www/style.css dist/www/
cp www/pkg/rlg_sfc.js www/pkg/rlg_sfc_bg.wasm www/pkg/rlg_sfc_campaign.js www/pkg/rlg_sfc_campaign_bg.wasm dist/www/pkg/
python3 scripts/single_file.py
# What the page fetches on navigation (the campaign's worker, script and
# module come only with a campaign), gzipped as a server would send it.
first=(dist/index.html dist/www/style.css dist/www/app.js dist/www/engine.js dist/www/protocol.js
       dist/www/worker.js dist/www/campaign.js dist/www/pkg/rlg_sfc.js dist/www/pkg/rlg_sfc_bg.wasm)
gz=0
for f in "${first[@]}"; do gz=$((gz + $(gzip -9 -c "$f" | wc -c))); done
echo "build: the first load is $gz bytes gzipped; the run view's wasm $(stat -c %s dist/www/pkg/rlg_sfc_bg.wasm) bytes, the campaign's $(stat -c %s dist/www/pkg/rlg_sfc_campaign_bg.wasm) bytes"
