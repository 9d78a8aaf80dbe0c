# Sourced by scripts/bench.sh and scripts/same-outputs.sh.
#
# baseline_source REF ROOT: the source tree of the git ref REF, extracted
# once (`git archive`) into ROOT/src-<short sha>; prints its directory.
baseline_source() {
  local sha src
  sha=$(git rev-parse --short "$1^{commit}")
  src="$2/src-$sha"
  if [ ! -s "$src/Cargo.toml" ]; then
    rm -rf "$src" && mkdir -p "$src"
    git archive "$sha" | tar -x -C "$src"
  fi
  echo "$src"
}
