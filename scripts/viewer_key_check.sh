#!/usr/bin/env bash
# Checks, in a real pcl_viewer on a virtual X display, that the key the demo prints for a field is
# the key pcl_viewer uses for it, and takes a screenshot after pressing it (issue 6).
#
# Usage: scripts/viewer_key_check.sh [FILE.pcd] [FIELD] [OUT.png]
#   defaults: out/demo_harmonics.pcd (written by scripts/quickstart_demo.sh), h1,
#             out/viewer_FIELD.png
#
# What it does: starts Xvfb and `pcl_viewer FILE`, presses `l` (pcl_viewer then prints its colour
# handlers, numbered from 1 in the order its keys reach them) and compares FIELD's number there
# with the key computed from the file's FIELDS line by the demo's rule (pcl_viewer_color_key in
# scripts/quickstart_demo.sh); then presses that key and writes a screenshot of the screen. Exit 0
# when both agree, 1 when they do not, 2 when a needed program is missing.
#
# Needs Xvfb, pcl_viewer, xdotool, xwd and netpbm (Debian: xvfb pcl-tools xdotool x11-apps
# netpbm). Not part of CI: it needs an X server with GL and synthetic key events, and it only
# checks pcl_viewer's behaviour, which the test test_tool_viewer_key pins from the same rule.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

file="${1:-out/demo_harmonics.pcd}"
field="${2:-h1}"
out="${3:-out/viewer_${field}.png}"

for p in Xvfb pcl_viewer xdotool xwd xwdtopnm pnmtopng; do
  command -v "${p}" >/dev/null || {
    echo "viewer_key_check: ${p} not found (apt-get install xvfb pcl-tools xdotool x11-apps netpbm)" >&2
    exit 2
  }
done
[[ -r "${file}" ]] || { echo "viewer_key_check: cannot read ${file}" >&2; exit 2; }

# shellcheck source=quickstart_demo.sh
source scripts/quickstart_demo.sh # functions only (it runs the demo only when executed)
set +e # the demo sets -e; here the failures of xdotool search (no window yet) are expected
# shellcheck disable=SC2046
expected=$(pcl_viewer_color_key "${field}" $(pcd_fields "${file}")) || {
  echo "viewer_key_check: no pcl_viewer key reaches ${field} in ${file}" >&2
  exit 1
}

log=$(mktemp)
display_number=$((90 + RANDOM % 100))
Xvfb ":${display_number}" -screen 0 800x600x24 >/dev/null 2>&1 &
xvfb=$!
cleanup() {
  kill "${viewer:-}" "${xvfb}" 2>/dev/null
  rm -f "${log}"
}
trap cleanup EXIT
export DISPLAY=":${display_number}"
sleep 2
stdbuf -oL -eL pcl_viewer "${file}" >"${log}" 2>&1 & # line-buffered: its listing is read while it runs
viewer=$!
window=""
for _ in $(seq 60); do # the window appears once the cloud is loaded
  window=$(xdotool search --name "PCD viewer" 2>/dev/null | head -1)
  [[ -n "${window}" ]] && break
  sleep 0.5
done
[[ -n "${window}" ]] || { echo "viewer_key_check: no pcl_viewer window appeared" >&2; exit 1; }
sleep 3
press() { xdotool key --window "${window}" "$1" 2>/dev/null; }

press l
sleep 2
handlers=$(grep -a -m1 "color handlers" "${log}")
echo "pcl_viewer: ${handlers}"
number=$(echo "${handlers}" | grep -o " ${field}([0-9]*)" | grep -o "[0-9]*)" | tr -d ')')
[[ -n "${number}" ]] || { echo "viewer_key_check: pcl_viewer lists no colour handler ${field}" >&2; exit 1; }
handler=$((number - 1)) # pcl_viewer prints handler k as k + 1
digit=$(((handler % 10 + 1) % 10))
if ((handler >= 10)); then actual="Ctrl+${digit}"; else actual="${digit}"; fi
echo "field ${field}: pcl_viewer handler number ${number} -> key ${actual}; demo rule -> key ${expected}"

press "$(echo "${actual}" | tr 'C' 'c')"
sleep 3
mkdir -p "$(dirname "${out}")"
xwd -root -silent | xwdtopnm 2>/dev/null | pnmtopng >"${out}" && echo "screenshot after pressing ${actual}: ${out}"

if [[ "${actual}" != "${expected}" ]]; then
  echo "viewer_key_check: the demo says ${expected}, pcl_viewer uses ${actual}" >&2
  exit 1
fi
echo "viewer_key_check: OK"
