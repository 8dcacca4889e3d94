#!/usr/bin/env bash
# Runs every libFuzzer target BUILD_DIR/fuzz/fuzz_* for SECONDS over a scratch copy of its seed corpus
# (fuzz/corpus/<parser>/), and fails if any target crashes, leaks, hangs or runs out of memory.
# Usage: scripts/run_fuzzers.sh BUILD_DIR SECONDS
set -euo pipefail

if [[ $# -ne 2 ]]; then
  echo "usage: $0 BUILD_DIR SECONDS" >&2
  exit 2
fi
build_dir=$1
seconds=$2
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
shopt -s nullglob
targets=("$build_dir"/fuzz/fuzz_*)
if [[ ${#targets[@]} -eq 0 ]]; then
  echo "no fuzz targets under $build_dir/fuzz (configure with -DMRF3D_BUILD_FUZZERS=ON and clang)" >&2
  exit 2
fi

work=$(mktemp -d "${TMPDIR:-/tmp}/mrf3d_fuzz.XXXXXX")
trap 'rm -rf "$work"' EXIT
failed=()
for target in "${targets[@]}"; do
  [[ -x $target && -f $target ]] || continue
  name=$(basename "$target")
  parser=${name#fuzz_}
  corpus="$work/$parser"
  mkdir -p "$corpus" "$work/artifacts/$parser"
  if [[ -d $repo/fuzz/corpus/$parser ]]; then
    cp -r "$repo/fuzz/corpus/$parser/." "$corpus/"
  fi
  echo "== $name: ${seconds}s over $(find "$corpus" -type f | wc -l) seeds"
  if "$target" "$corpus" -max_total_time="$seconds" -max_len=8192 -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$work/artifacts/$parser/" >"$work/$name.log" 2>&1; then
    grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$work/$name.log" | sed 's/^/   /' || true
  else
    echo "   FAILED: $name (log tail and crashing inputs follow)"
    tail -n 40 "$work/$name.log" | sed 's/^/   | /'
    mkdir -p "$build_dir/fuzz-artifacts/$parser"
    cp -r "$work/artifacts/$parser/." "$build_dir/fuzz-artifacts/$parser/" 2>/dev/null || true
    echo "   crashing inputs copied to $build_dir/fuzz-artifacts/$parser/"
    failed+=("$name")
  fi
done

if [[ ${#failed[@]} -gt 0 ]]; then
  echo "fuzzing found problems in: ${failed[*]}" >&2
  exit 1
fi
echo "all ${#targets[@]} fuzz targets ran ${seconds}s without a crash"
