#!/usr/bin/env bash
# Builds tests/fuzz/fuzz_loader.c with clang's libFuzzer, AddressSanitizer and UBSan, then fuzzes for a
# bounded time from the seed corpus. Fails on any crash, sanitizer report, leak or timeout; exits 77
# (CTest: skipped) when clang cannot build a libFuzzer binary here.
# Usage: run_fuzzer.sh CLANG SOURCE INCLUDE_DIR SEED_CORPUS WORK_DIR SECONDS
set -euo pipefail
clang=$1 src=$2 inc=$3 seeds=$4 work=$5 seconds=$6

mkdir -p "$work"
bin="$work/fuzz_loader"
if ! "$clang" -g -O1 -std=c99 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
      -I"$inc" "$src" -o "$bin" 2>"$work/build.log"; then
  cat "$work/build.log" >&2
  echo "run_fuzzer: $clang cannot build a libFuzzer target here; skipping" >&2
  exit 77
fi

# New inputs go to a fresh corpus in the build tree; the checked-in seeds are only read.
rm -rf "$work/corpus"
mkdir -p "$work/corpus"
"$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
  -artifact_prefix="$work/" "$work/corpus" "$seeds"
