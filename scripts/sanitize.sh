#!/usr/bin/env bash
# Builds the tests with AddressSanitizer and UndefinedBehaviorSanitizer (-DIVM_SANITIZE=ON) in their
# own build tree and runs the loader's tests there: the GoogleTest suites of loader/ivm.h and the
# format (Loader*, Spec*, GoldenFile*) and the CTest tests labelled "loader" (C99 reader, zero
# allocations, compile checks; the fuzzer has its own sanitizers and is left to ctest -L fuzz).
# Any sanitizer report aborts the test that triggered it, so this script fails on the first one.
#
# Usage: scripts/sanitize.sh [--all] [BUILD_DIR]    (default BUILD_DIR: build-asan)
#   --all    run the whole test suite under the sanitizers, not only the loader's tests
# Environment: IVM_JOBS (default 2) parallel build and test jobs.
#
# The default test run already has the sanitizer build of the loader's and writer's tests (CTest
# sanitize_loader_tests, tests/sanitize/). This script is for more: the whole suite with --all, which
# builds CGAL, OpenMesh and TBB users with the sanitizers too and takes well over 5 minutes on 2 cores.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
all=0
if [ "${1:-}" = "--all" ]; then
  all=1
  shift
fi
build=${1:-$root/build-asan}
jobs=${IVM_JOBS:-2}

generator=()
if [ ! -f "$build/CMakeCache.txt" ] && command -v ninja >/dev/null; then generator=(-G Ninja); fi
cmake -S "$root" -B "$build" "${generator[@]}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DIVM_SANITIZE=ON -DIVM_BUILD_BENCH=OFF

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:detect_stack_use_after_return=1:strict_init_order=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

if [ "$all" = 1 ]; then
  cmake --build "$build" -j "$jobs"
  ctest --test-dir "$build" -E '^fuzz_loader$' --output-on-failure -j "$jobs"
  exit 0
fi

cmake --build "$build" -j "$jobs" --target ivm_tests ivm_read_example_c99 ivm_zero_alloc
"$build/tests/ivm_tests" --gtest_filter='Loader*:Spec*:GoldenFile*' --gtest_brief=1
ctest --test-dir "$build" -L loader -E '^fuzz_loader$' --output-on-failure -j "$jobs"
echo "sanitize: loader tests passed under AddressSanitizer and UndefinedBehaviorSanitizer"
