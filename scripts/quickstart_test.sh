#!/usr/bin/env bash
# Quick start, command 2: install missing Debian packages, build (Release) and run the whole
# test suite with ctest; then a bounded libFuzzer run of the PCD -> harmonics path (issue 8):
# scripts/fuzz.sh builds the library with clang, ASan + UBSan and fuzzer instrumentation, replays
# the seed corpus and fuzzes for PCL_PBMH_FUZZ_SECONDS; then the reliability tests on that same
# instrumented library (scripts/fuzz.sh --tests: CI's sanitizer test subset, one more executable).
# Exits non-zero when any step or any test fails, when no test ran, or when the fuzzer or a
# sanitizer finds something (crash, sanitizer report, broken contract, hang). Run from anywhere;
# as root on a fresh Debian 12 (see scripts/install_deps.sh).
#
# The larger ASan + UBSan test subset (scripts/sanitize.sh --ci: a second, gcc-instrumented build)
# is not run by default: it does not fit CI's time budget on 2 cores next to the rest (measured,
# docs/RELIABILITY.md); set PCL_PBMH_SANITIZE_SUBSET=1 to add it at the end.
#
# Environment: PCL_PBMH_BUILD_DIR (default: build), PCL_PBMH_JOBS (default: nproc),
#              PCL_PBMH_SKIP_DEPS=1 to skip the package steps,
#              PCL_PBMH_SKIP_SANITIZERS=1 to skip the fuzz run and the sanitizer tests, for local use,
#              PCL_PBMH_FUZZ_SECONDS (default: 120, an upper bound), PCL_PBMH_FUZZ_SEED (default 1),
#              PCL_PBMH_FUZZ_RUNS (default 600), PCL_PBMH_SANITIZE_SUBSET=1 (see above).
#              The fuzz run is deterministic here (fixed seed, fixed number of inputs): CI runs the
#              same inputs every time for the same code, so a red CI is a reproducible finding, not
#              luck. Exploring with fresh seeds is `scripts/fuzz.sh SECONDS` (see fuzz/README.md).
#              The fuzz and sanitizer builds use build-fuzz/ and build-asan/ (see those scripts).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

build_dir="${PCL_PBMH_BUILD_DIR:-build}"
jobs="${PCL_PBMH_JOBS:-$(nproc)}"
fuzz_seconds="${PCL_PBMH_FUZZ_SECONDS:-120}"
fuzz_seed="${PCL_PBMH_FUZZ_SEED:-1}"
fuzz_runs="${PCL_PBMH_FUZZ_RUNS:-600}"
t0=$(date +%s)

bash scripts/install_deps.sh

echo "[quickstart_test] configure ${build_dir}/ (Release)"
cmake -S . -B "${build_dir}" -DCMAKE_BUILD_TYPE=Release -DPCL_PBMH_BUILD_TESTS=ON
echo "[quickstart_test] build with ${jobs} jobs"
cmake --build "${build_dir}" --parallel "${jobs}"
echo "[quickstart_test] ctest"
# --no-tests=error: an empty test list is a failure, not a pass.
ctest --test-dir "${build_dir}" --output-on-failure --no-tests=error --parallel "${jobs}"
t1=$(date +%s)
echo "[quickstart_test] all tests passed ($((t1 - t0)) s)"

if [[ "${PCL_PBMH_SKIP_SANITIZERS:-0}" == "1" ]]; then
  echo "[quickstart_test] PCL_PBMH_SKIP_SANITIZERS=1: fuzz run skipped"
  exit 0
fi

echo "[quickstart_test] bounded fuzz run (clang, ASan + UBSan): scripts/fuzz.sh ${fuzz_seconds}," \
  "seed ${fuzz_seed}, ${fuzz_runs} inputs"
PCL_PBMH_JOBS="${jobs}" PCL_PBMH_FUZZ_ARGS="-seed=${fuzz_seed} -runs=${fuzz_runs} ${PCL_PBMH_FUZZ_ARGS:-}" \
  bash scripts/fuzz.sh "${fuzz_seconds}"
t2=$(date +%s)
echo "[quickstart_test] fuzz run passed ($((t2 - t1)) s)"
echo "[quickstart_test] reliability tests under ASan + UBSan: scripts/fuzz.sh --tests"
PCL_PBMH_JOBS="${jobs}" PCL_PBMH_SKIP_DEPS=1 bash scripts/fuzz.sh --tests
t2=$(date +%s)

if [[ "${PCL_PBMH_SANITIZE_SUBSET:-0}" == "1" ]]; then
  echo "[quickstart_test] ASan + UBSan test subset: scripts/sanitize.sh --ci"
  PCL_PBMH_JOBS="${jobs}" bash scripts/sanitize.sh --ci
  echo "[quickstart_test] sanitizer subset passed ($(($(date +%s) - t2)) s)"
fi
echo "[quickstart_test] everything passed ($(($(date +%s) - t0)) s)"
