# rlg-sfc — the two commands of the setup contract, and a few more.
#   make serve   build the page into dist/ and serve it on http://127.0.0.1:8080/
#   make test    every test: native, wasm in headless Chromium, end-to-end
.PHONY: serve build test bench cli same-outputs

serve:
	scripts/serve.sh

build:
	scripts/build.sh

test:
	scripts/test.sh

cli:
	cargo build --release

# Native, wasm (node) and pandas+scipy side by side on 20 000 and 1 000 000 revolutions.
bench:
	scripts/bench.sh

# Every analyze output byte for byte as the baseline build's (SAME_BASE=<ref>, default HEAD).
same-outputs:
	scripts/same-outputs.sh
