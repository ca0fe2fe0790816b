#!/usr/bin/env bash
# AddressSanitizer + UndefinedBehaviorSanitizer build of the whole test suite (issue 8), then ctest.
# Every sanitizer report is fatal (the test fails): ASan aborts, UBSan halts on the first error
# (-fno-sanitize-recover=undefined), LeakSanitizer reports leaks at exit.
#
# Usage: scripts/sanitize.sh [--ci] [ctest -R regex]
#   (no argument)  build everything and run every test (the full run, see docs/RELIABILITY.md)
#   --ci           the reduced subset sized for CI (library-level pipeline tests; see RELIABILITY.md)
#   REGEX          build everything, run only the tests whose name matches REGEX
#
# Environment: PCL_PBMH_ASAN_BUILD_DIR (default: build-asan), PCL_PBMH_JOBS (default: nproc),
#              PCL_PBMH_SKIP_DEPS=1 to skip the package step.
#
# The package.* ctest entries are excluded: they install the library and build a consumer without
# sanitizer flags, which cannot link or load an ASan-instrumented library ("ASan runtime does not
# come first in initial library list"); they test packaging, not memory safety, and run in the
# normal Release suite.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

build_dir="${PCL_PBMH_ASAN_BUILD_DIR:-build-asan}"
jobs="${PCL_PBMH_JOBS:-$(nproc)}"

# Test executables of the CI subset, and the one tool they run (test_voronoi_area runs
# pcl_pbmh_voronoi_area; test_determinism re-runs itself): the whole library pipeline on
# degenerate and ordinary inputs, the eigen solver, file loading, and determinism. No other tool
# is built for --ci: only the tool tests (not in the subset) run them.
ci_targets=(test_reliability test_determinism test_manifold_harmonics test_point_laplacian
            test_voronoi_area test_tool_common test_radius_graph test_tangent_voronoi_cell
            test_delaunay_2d pcl_pbmh_voronoi_area)
ci_regex='^(Reliability|Determinism|ManifoldHarmonics|PointLaplacian|VoronoiArea|ExactKdTree|ToolCommon|RadiusGraph|TangentVoronoiCell|Delaunay2D)'

targets=()
regex=""
exclude='^package\.'
case "${1:-}" in
  --ci)
    targets=("${ci_targets[@]}")
    regex="${ci_regex}"
    ;;
  -h | --help)
    sed -n '2,20p' "$0"
    exit 0
    ;;
  "") ;;
  *) regex="$1" ;;
esac

bash scripts/install_deps.sh

start=$(date +%s)
echo "[sanitize] configure ${build_dir}/ (RelWithDebInfo, PCL_PBMH_SANITIZE=ON)"
# Only the subset's executables (those whose source exists), as the one target pcl_pbmh_subset
# (CMakeLists.txt): `--target a b c` would build them one after another, one job each.
existing=()
for t in "${targets[@]}"; do
  if [[ -f "test/${t}.cpp" || -f "tools/${t}.cpp" ]]; then existing+=("${t}"); fi
done
subset="$(IFS=';'; echo "${existing[*]}")"
# RelWithDebInfo: optimised like the release (so the numerics run in reasonable time) with line
# tables, so reports name files and lines.
cmake -S . -B "${build_dir}" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPCL_PBMH_SANITIZE=ON \
  -DPCL_PBMH_BUILD_TESTS=ON -DPCL_PBMH_BUILD_BENCHMARKS=OFF "-DPCL_PBMH_SUBSET_TARGETS=${subset}"
echo "[sanitize] build with ${jobs} jobs: ${existing[*]:-everything}"
if [[ ${#existing[@]} -gt 0 ]]; then
  cmake --build "${build_dir}" --parallel "${jobs}" --target pcl_pbmh_subset
else
  cmake --build "${build_dir}" --parallel "${jobs}"
fi
built=$(date +%s)

# halt_on_error / abort_on_error: the first report fails the test. detect_leaks: on by default on
# Linux, explicit here. Child processes (tools run by the tests) inherit these.
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:strict_string_checks=1:check_initialization_order=1:detect_stack_use_after_return=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
# Mesa's software GL driver (swrast_dri.so, loaded by VTK's window in pcl_pbmh_render) keeps two
# 56-byte blocks in its own globals and is dlclose'd at exit, after which LeakSanitizer no longer
# sees those roots and reports the blocks as leaked (docs/RELIABILITY.md, finding 5). Preloading
# the driver (after the ASan runtime, which must come first) keeps it mapped until the leak check:
# the render tests then run with leak detection on, and any leak of our own is still reported.
swrast=/usr/lib/x86_64-linux-gnu/dri/swrast_dri.so
if [[ -f "${swrast}" && -z "${PCL_PBMH_DISPLAY_WRAPPER:-}" ]]; then
  export PCL_PBMH_DISPLAY_WRAPPER="env LD_PRELOAD=$(gcc -print-file-name=libasan.so):${swrast}"
fi
ctest_args=(--test-dir "${build_dir}" --output-on-failure --no-tests=error --parallel "${jobs}"
            --exclude-regex "${exclude}" --timeout 1800)
[[ -n "${regex}" ]] && ctest_args+=(--tests-regex "${regex}")
echo "[sanitize] ctest ${ctest_args[*]}"
ctest "${ctest_args[@]}"
done_at=$(date +%s)
echo "[sanitize] all sanitized tests passed (build $((built - start)) s, tests $((done_at - built)) s)"
