#!/usr/bin/env bash
# Quick start, command 2: install missing Debian packages, build (Release) and run the whole
# test suite with ctest. Exits non-zero when any step or any test fails, or when no test ran.
# Run from anywhere; as root on a fresh Debian 12 (see scripts/install_deps.sh).
#
# Environment: PCL_PBMH_BUILD_DIR (default: build), PCL_PBMH_JOBS (default: nproc),
#              PCL_PBMH_SKIP_DEPS=1 to skip the package step.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

build_dir="${PCL_PBMH_BUILD_DIR:-build}"
jobs="${PCL_PBMH_JOBS:-$(nproc)}"

bash scripts/install_deps.sh

echo "[quickstart_test] configure ${build_dir}/ (Release)"
cmake -S . -B "${build_dir}" -DCMAKE_BUILD_TYPE=Release -DPCL_PBMH_BUILD_TESTS=ON
echo "[quickstart_test] build with ${jobs} jobs"
cmake --build "${build_dir}" --parallel "${jobs}"
echo "[quickstart_test] ctest"
# --no-tests=error: an empty test list is a failure, not a pass.
ctest --test-dir "${build_dir}" --output-on-failure --no-tests=error --parallel "${jobs}"
echo "[quickstart_test] all tests passed"
