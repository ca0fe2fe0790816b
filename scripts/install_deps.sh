#!/usr/bin/env bash
# Install the Debian 12 packages pcl_pbmh needs to build, test and run its demo.
#
# Idempotent: only packages that are not installed yet are installed, and `apt-get update` runs
# only when something is missing. Non-interactive (safe for CI: no stdin, CI=true).
# Needs root for installing (or sudo). Set PCL_PBMH_SKIP_DEPS=1 to skip this step entirely.
set -euo pipefail

# Why each package (see CMakeLists.txt and test/CMakeLists.txt):
packages=(
  build-essential    # C and C++ compiler, make (C: see the VTK/MPI note in CMakeLists.txt)
  cmake              # >= 3.25 (Debian 12 ships 3.25.1)
  libpcl-dev         # PCL 1.13: common io search kdtree features (+ visualization, pulls VTK 9.1)
  libeigen3-dev      # Eigen 3.4 (Eigen3::Eigen)
  libspectra-dev     # Spectra 1.0 eigen solvers (Spectra::Spectra)
  libsuitesparse-dev # CHOLMOD sparse Cholesky for the shift-invert eigen solver
  libopenblas0-pthread # optimised BLAS under CHOLMOD (becomes libblas.so.3 via update-alternatives):
                       # supernodal factorisation 6x faster than the reference BLAS, docs/BENCHMARKS.md
  liblz4-dev         # LZ4, needed by FLANN's headers (see CMakeLists.txt; comes with libpcl-dev)
  libboost-dev       # Boost headers, find_package(Boost) as PCL needs it
  libgtest-dev       # GoogleTest for the test suite
  libxml2-utils      # xmllint: the package.xml test
  xvfb               # off-screen X server: pcl_pbmh_render (PCLVisualizer) under xvfb-run
  xauth              # needed by xvfb-run
  libgl1-mesa-dri    # software OpenGL for rendering under Xvfb
  pcl-tools          # pcl_viewer, to look at the results (optional for users)
)

if [[ "${PCL_PBMH_SKIP_DEPS:-0}" == "1" ]]; then
  echo "[install_deps] PCL_PBMH_SKIP_DEPS=1: not checking Debian packages"
  exit 0
fi

if ! command -v dpkg-query >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
  echo "[install_deps] error: dpkg/apt-get not found: this script is for Debian 12 (bookworm)." >&2
  echo "[install_deps] install the equivalent of: ${packages[*]}" >&2
  exit 1
fi

missing=()
for p in "${packages[@]}"; do
  # dpkg-query's status, not its exit code: a removed package with leftover config files
  # ("deinstall ok config-files") is known to dpkg but not installed.
  if [[ "$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)" != "install ok installed" ]]; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "[install_deps] all ${#packages[@]} Debian packages are already installed"
  exit 0
fi

echo "[install_deps] installing: ${missing[*]}"
if [[ "$(id -u)" -eq 0 ]]; then
  as_root=()
elif command -v sudo >/dev/null 2>&1; then
  as_root=(sudo)
else
  echo "[install_deps] error: missing packages (${missing[*]}) and not root (no sudo)." >&2
  echo "[install_deps] run as root, or install them yourself and set PCL_PBMH_SKIP_DEPS=1" >&2
  exit 1
fi

export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q </dev/null
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive \
  apt-get install -y -q --no-install-recommends "${missing[@]}" </dev/null
echo "[install_deps] done"
