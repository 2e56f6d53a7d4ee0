#!/usr/bin/env bash
# Render rate and CPU of the simulated phone camera (sim_camera_node's rendering + JPEG, uni_nav/synth/view.h) at
# its default size, against the same view cast at full scale (the baseline, measured in the same run): medians of
# N frames along a 10 Hz drive at 1 m/s down the street (uni_sim_view --bench), repeated R times.
# Usage: scripts/bench_sim_camera.sh [FRAMES (default 200)] [REPEAT (default 3)]   (needs a build; one core)
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,5p' "$0"; exit 0 ;; esac
frames="${1:-200}"; repeat="${2:-3}"
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
view="$UNI_NAV_BUILD/devel/lib/uni_nav/uni_sim_view"
[ -x "$view" ] || { echo "bench_sim_camera.sh: $view missing: run scripts/setup.sh" >&2; exit 1; }
for r in $(seq 1 "$repeat"); do
  for scale in 0.5 1; do
    echo "[bench] run $r, 640x360 cast at $scale:"
    taskset -c 0 "$view" --base 20,0,0 --size 640x360 --render-scale "$scale" --bench "$frames" | sed 's/^/  /'
  done
done | tee /dev/stderr | /usr/bin/python3 -c '
import re, statistics, sys
cpu = {"0.50": [], "1.00": []}
scale = None
for line in sys.stdin:
    m = re.search(r"cast at ([0-9.]+):", line)
    if m:
        scale = m.group(1)
    m = re.search(r"CPU p50 ([0-9.]+) ms", line)
    if m and scale in cpu:
        cpu[scale].append(float(m.group(1)))
d, f = statistics.median(cpu["0.50"]), statistics.median(cpu["1.00"])
print("[bench] CPU per frame (render + JPEG), median over runs: default (640x360 cast at 0.5) %.2f ms = %.0f frames/s "
      "on one core; full-scale cast (baseline) %.2f ms = %.0f frames/s; ratio %.2f" % (d, 1000 / d, f, 1000 / f, f / d))
'
