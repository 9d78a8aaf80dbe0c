#!/usr/bin/env bash
# Builds dist/ and serves it on 127.0.0.1 (PORT, default 8080).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
port="${PORT:-8080}"
echo
echo "rlg-sfc is served at http://127.0.0.1:${port}/   (Ctrl-C stops it)"
exec python3 -m http.server "$port" --bind 127.0.0.1 --directory dist
