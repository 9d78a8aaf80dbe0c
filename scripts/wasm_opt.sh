#!/usr/bin/env bash
# Optimizes a wasm-bindgen output file in place with binaryen's wasm-opt
# (npm package, installed by scripts/setup.sh), as the page's build and the
# benchmark both do, so the benchmark times the page's module. -O3: within
# 2 % of -Oz's size and 5–8 % faster than it on the 1M run (bench/README.md);
# the features are those rustc emits for wasm32 (with SIMD, .cargo/config.toml).
# Without wasm-opt the file is left as it is.
set -euo pipefail
cd "$(dirname "$0")/.."
file="$1"
if [ -x node_modules/.bin/wasm-opt ]; then
  node_modules/.bin/wasm-opt -O3 --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext \
    --enable-mutable-globals --enable-reference-types --enable-multivalue --enable-simd \
    "$file" -o "$file.opt"
  mv "$file.opt" "$file"
fi
