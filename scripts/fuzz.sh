#!/usr/bin/env bash
# Bounded libFuzzer run of the PCD -> harmonics path (fuzz/fuzz_pcd_harmonics.cpp, issue 8).
#
# Usage: scripts/fuzz.sh [SECONDS]          fuzz for SECONDS (default 120), then stop
#        scripts/fuzz.sh --replay FILE...   run the target once on each FILE (a crash artifact)
#        scripts/fuzz.sh --make-corpus      regenerate the seed corpus fuzz/corpus/ from code
#        scripts/fuzz.sh --tests            the reliability tests (test/test_reliability.cpp) on the
#                                           same instrumented library: CI's sanitizer test subset
#
# Steps: install clang and its runtime (libFuzzer, sanitizers) if missing; build fuzz/ with clang
# (-fsanitize=fuzzer,address,undefined) in PCL_PBMH_FUZZ_BUILD_DIR (default build-fuzz), only the
# executable the mode needs; replay the seed corpus once (must pass); fuzz with the seeds plus the
# corpus grown by earlier runs in the build directory. Exit 0 when nothing was found; otherwise
# libFuzzer's non-zero code, the crashing input saved under <build>/artifacts/ (turn it into a
# regression test, see fuzz/README.md).
#
# Environment: PCL_PBMH_FUZZ_BUILD_DIR, PCL_PBMH_JOBS (default nproc), PCL_PBMH_SKIP_DEPS=1,
#              PCL_PBMH_FUZZ_ARGS (extra libFuzzer flags).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

build_dir="${PCL_PBMH_FUZZ_BUILD_DIR:-build-fuzz}"
jobs="${PCL_PBMH_JOBS:-$(nproc)}"

# ---- dependencies: the project's, plus clang with libFuzzer and the sanitizer runtimes ----
bash scripts/install_deps.sh
fuzz_packages=(clang libclang-rt-14-dev)
if [[ "${PCL_PBMH_SKIP_DEPS:-0}" != "1" ]]; then
  missing=()
  for p in "${fuzz_packages[@]}"; do
    if [[ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" != "install ok installed" ]]; then
      missing+=("$p")
    fi
  done
  if [[ ${#missing[@]} -gt 0 ]]; then
    echo "[fuzz] installing: ${missing[*]}"
    as_root=()
    if [[ "$(id -u)" -ne 0 ]]; then as_root=(sudo); fi
    "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q </dev/null
    "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive \
      apt-get install -y -q --no-install-recommends "${missing[@]}" </dev/null
  fi
fi

# Build only the executable the mode runs (the instrumented library is most of the build).
case "${1:-}" in
  --make-corpus) target=fuzz_make_corpus ;;
  --replay) target=fuzz_pcd_harmonics_replay ;;
  --tests) target=sanitized_reliability ;;
  *) target=fuzz_pcd_harmonics ;;
esac
start=$(date +%s)
cmake -S fuzz -B "${build_dir}" -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ >/dev/null
cmake --build "${build_dir}" --parallel "${jobs}" --target "${target}"
built=$(date +%s)

export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

case "${1:-}" in
  --make-corpus)
    rm -f fuzz/corpus/*.pcd
    "${build_dir}/fuzz_make_corpus" fuzz/corpus
    exit 0
    ;;
  --replay)
    shift
    exec "${build_dir}/fuzz_pcd_harmonics_replay" "$@"
    ;;
  --tests)
    echo "[fuzz] reliability tests under ASan + UBSan (build took $((built - start)) s)"
    # Any sanitizer report aborts the executable (abort_on_error, -fno-sanitize-recover): the
    # script fails with it, as it does on a failing test.
    "${build_dir}/sanitized_reliability" --gtest_brief=1
    echo "[fuzz] reliability tests clean under ASan + UBSan ($(($(date +%s) - built)) s)"
    exit 0
    ;;
esac
seconds="${1:-120}"
[[ "${seconds}" =~ ^[0-9]+$ ]] || { echo "[fuzz] error: SECONDS must be a whole number, got '${seconds}'" >&2; exit 2; }

echo "[fuzz] replay the seed corpus"
# libFuzzer runs each file given as an argument once (no fuzzing) and fails on the first finding.
seeds=(fuzz/corpus/*)
"${build_dir}/fuzz_pcd_harmonics" "${seeds[@]}" >"${build_dir}/seed_replay.log" 2>&1 ||
  { cat "${build_dir}/seed_replay.log" >&2; echo "[fuzz] a seed input fails" >&2; exit 1; }
echo "[fuzz] replayed ${#seeds[@]} seeds"

mkdir -p "${build_dir}/corpus" "${build_dir}/artifacts"
echo "[fuzz] fuzz for ${seconds} s (build took $((built - start)) s)"
# -timeout: one input may take at most 30 s (a hang is a finding); -rss_limit_mb: an input that
# needs more memory is a finding too; -max_len: the target ignores larger inputs anyway.
# shellcheck disable=SC2086
"${build_dir}/fuzz_pcd_harmonics" -max_total_time="${seconds}" -timeout=30 -rss_limit_mb=2048 \
  -max_len=65536 -print_final_stats=1 -artifact_prefix="${build_dir}/artifacts/" \
  ${PCL_PBMH_FUZZ_ARGS:-} "${build_dir}/corpus" fuzz/corpus
echo "[fuzz] no crash, hang or contract violation in ${seconds} s"
