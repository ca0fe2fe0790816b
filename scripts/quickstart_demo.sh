#!/usr/bin/env bash
# Quick start, command 1: install missing Debian packages, build the tools (Release) and run the
# main job on the default input: compute the manifold harmonic bases of a point cloud and write a
# PCD whose basis fields h0, h1, ... pcl_viewer can colour by; render PNGs if the render tool is
# built. Every required stage that fails stops the script with a non-zero exit code.
# Run from anywhere; as root on a fresh Debian 12 (see scripts/install_deps.sh).
#
# Environment: PCL_PBMH_BUILD_DIR (default: build), PCL_PBMH_JOBS (default: nproc),
#              PCL_PBMH_OUT_DIR (default: out), PCL_PBMH_SKIP_DEPS=1 to skip the package step.
set -euo pipefail
build_dir="${PCL_PBMH_BUILD_DIR:-build}"
jobs="${PCL_PBMH_JOBS:-$(nproc)}"
out_dir="${PCL_PBMH_OUT_DIR:-out}"
num_bases=100        # eigenpairs computed
shown_fields=16      # h0 .. h15 written to the PCD (pcl_viewer's keys reach 19 fields: see below)

die() {
  echo "[quickstart_demo] FAILED: $*" >&2
  exit 1
}
have_tool() { [[ -f "tools/$1.cpp" ]]; }
run_stage() { # run_stage NAME COMMAND...: run a required stage, fail loudly
  local name="$1"
  shift
  echo "[quickstart_demo] ${name}: $*"
  "$@" || die "stage '${name}' exited with status $?"
}

# pcl_viewer_color_key FIELD NAME...: the key of pcl_viewer (PCL 1.13, tools/pcd_viewer.cpp) that
# colours a cloud by FIELD, for a PCD whose FIELDS line is NAME... (in file order). Prints "5",
# "0" or "Ctrl+2"; fails (status 1) when FIELD is not in the list or no key reaches it.
# How pcl_viewer assigns them (read from its source): colour handler 0 is a random colour, then
# one handler per field in file order, every field except "_" (padding) and vp_x vp_y vp_z vx vy
# vz; the interactor (visualization/src/interactor_style.cpp) maps key 1..9 to handler 0..8, key 0
# to handler 9, and Ctrl + the same keys to handlers 10..19. Handler 20 and above have no key.
pcl_viewer_color_key() {
  local want="$1"
  shift
  local handler=1 name
  for name in "$@"; do
    case "${name}" in _ | vp_x | vp_y | vp_z | vx | vy | vz) continue ;; esac
    if [[ "${name}" == "${want}" ]]; then
      ((handler <= 19)) || return 1
      local digit=$(((handler % 10 + 1) % 10))
      if ((handler >= 10)); then echo "Ctrl+${digit}"; else echo "${digit}"; fi
      return 0
    fi
    handler=$((handler + 1))
  done
  return 1
}

# pcd_fields FILE: the names on the FIELDS line of a PCD header (the header is text even in
# binary files), space separated.
pcd_fields() {
  head -c 4096 "$1" | tr -d '\r' | grep -a -m1 '^FIELDS' | cut -d' ' -f2- || true
}

# The demo itself (the functions above can be sourced without running it, for the tests).
main() {
  cd "$(dirname "${BASH_SOURCE[0]}")/.."

  bash scripts/install_deps.sh

  # ---- build only the tools the demo runs ----
  targets=()
  for t in pcl_pbmh_generate pcl_pbmh_harmonics pcl_pbmh_filter pcl_pbmh_render; do
    if have_tool "$t"; then targets+=("$t"); fi
  done
  have_tool pcl_pbmh_harmonics ||
    die "tools/pcl_pbmh_harmonics.cpp does not exist yet (TODO: the harmonics tool is being written)"
  run_stage configure cmake -S . -B "${build_dir}" -DCMAKE_BUILD_TYPE=Release
  run_stage build cmake --build "${build_dir}" --parallel "${jobs}" --target "${targets[@]}"
  bin="${build_dir}"
  mkdir -p "${out_dir}"

  # ---- input: the bundled cloud if there is one, else a generated default cloud ----
  input="${out_dir}/demo_input.pcd"
  if [[ -f data/demo_input.pcd ]]; then
    cp data/demo_input.pcd "${input}"
    echo "[quickstart_demo] input: bundled data/demo_input.pcd"
  elif have_tool pcl_pbmh_generate; then
    # The paper's two-hole torus "Eight" (Fig. 7), the tool's default 5000 blue-noise points.
    # TODO(main engineer): confirm the demo shape and size once pcl_pbmh_generate is final.
    run_stage generate "${bin}/pcl_pbmh_generate" eight "${input}"
  else
    die "no demo input: neither data/demo_input.pcd nor tools/pcl_pbmh_generate.cpp exists (TODO)"
  fi
  [[ -s "${input}" ]] || die "the input ${input} was not written"

  # ---- the main job: manifold harmonic bases ----
  result="${out_dir}/demo_harmonics.pcd"
  eigenvalues="${out_dir}/demo_eigenvalues.txt"
  rm -f "${result}" "${eigenvalues}"
  basis="${out_dir}/demo_basis.bin"
  basis_args=()
  if have_tool pcl_pbmh_filter; then basis_args=(-basis "${basis}"); fi # reused by the filter
  run_stage harmonics "${bin}/pcl_pbmh_harmonics" "${input}" "${result}" -n "${num_bases}" \
    -fields "${shown_fields}" -eigenvalues "${eigenvalues}" "${basis_args[@]}"
  [[ -s "${eigenvalues}" ]] || die "pcl_pbmh_harmonics did not write ${eigenvalues}"
  [[ -s "${result}" ]] || die "pcl_pbmh_harmonics did not write ${result}"
  # The PCD header is text even for binary files: check the basis fields are there.
  fields_line="$(pcd_fields "${result}")"
  for ((i = 0; i < shown_fields; ++i)); do
    [[ " ${fields_line} " == *" h${i} "* ]] || die "${result} has no field h${i} (FIELDS ${fields_line})"
  done
  echo "[quickstart_demo] ${result}: FIELDS ${fields_line}"
  # Which pcl_viewer key shows h1 in that file, from its actual field order.
  # shellcheck disable=SC2086 # the field names are words on purpose
  h1_key="$(pcl_viewer_color_key h1 ${fields_line})" ||
    die "pcl_viewer has no key for h1 in ${result} (more than 18 fields before it: FIELDS ${fields_line})"

  # ---- optional stages (run when their tools exist) ----
  # Spectral low-pass filtering of x, y, z with the same basis (paper section 5.4).
  filtered=""
  if have_tool pcl_pbmh_filter; then
    filtered="${out_dir}/demo_lowpass.pcd"
    rm -f "${filtered}"
    # TODO(main engineer): choose the demo filter (lowpass / smooth / enhance) and its parameters.
    run_stage filter "${bin}/pcl_pbmh_filter" "${input}" "${filtered}" -basis "${basis}" \
      -filter lowpass -keep 20
    [[ -s "${filtered}" ]] || die "pcl_pbmh_filter did not write ${filtered}"
  fi

  pngs=()
  if have_tool pcl_pbmh_render; then
    render=("${bin}/pcl_pbmh_render")
    if [[ -z "${DISPLAY:-}" ]]; then
      render=(xvfb-run -a -s "-screen 0 1280x1024x24" "${render[@]}")
    fi
    for field in h1 h2 h3 h6; do
      png="${out_dir}/demo_${field}.png"
      run_stage "render ${field}" "${render[@]}" "${result}" "${png}" -field "${field}" -quiet
      [[ -s "${png}" ]] || die "pcl_pbmh_render did not write ${png}"
      pngs+=("${png}")
    done
    if [[ -n "${filtered}" ]]; then
      png="${out_dir}/demo_lowpass_z.png"
      run_stage "render lowpass" "${render[@]}" "${filtered}" "${png}" -field z -quiet
      [[ -s "${png}" ]] || die "pcl_pbmh_render did not write ${png}"
      pngs+=("${png}")
    fi
  else
    echo "[quickstart_demo] render: skipped (tools/pcl_pbmh_render.cpp does not exist yet)"
  fi

  cat <<MSG

[quickstart_demo] done.
  result : ${result}   (input fields + manifold harmonic bases h0 .. h$((shown_fields - 1)))
  spectrum: ${eigenvalues}   (${num_bases} eigenvalues, ascending)
  filtered: ${filtered:-(no filter tool yet)}   (x, y, z low-passed to the first 20 bases)
  images : ${pngs[*]:-(none)}
Look at the bases interactively (needs a display):
  pcl_viewer ${result}
then press ${h1_key} to colour the points by h1 (the first non-constant basis function).
pcl_viewer has one colour key per field in file order (key 1: random colour; FIELDS ${fields_line});
1..9, 0, then Ctrl+1..9, Ctrl+0. 'l' in the viewer lists them.
MSG
}

if [[ "${BASH_SOURCE[0]}" == "$0" ]]; then
  main "$@"
fi
