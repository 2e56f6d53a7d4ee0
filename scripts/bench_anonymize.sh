#!/usr/bin/env bash
# uni_anonymize benchmark: RGB frames per second at 1280x720 (a 10-minute recording has 18000 frames), per detector
# path, against a baseline in the same run: `uni_mcap validate` of the same file (reading, decompressing and
# CRC-checking every chunk: the cost of reading alone).
# Usage: scripts/bench_anonymize.sh [--seconds S] [--repeat N] [--dir DIR]
#   The recording (uni_synth, S seconds, default 20, 1280x720, RGB ray cast at 1/8 size and resized) is made in DIR
#   (default /tmp/uni_nav_bench_anonymize) once. Paths: the cascades on every frame; the cascades every 3rd frame
#   (--detect-every 3 --hold 2 --max-gap 3); the EgoBlur path with the test module center_box.pt
#   (test/privacy/make_egoblur_test_models.py: a box in every frame, so every frame is blurred and re-encoded; this
#   times the C++ pipeline, NOT the real EgoBlur model, which is a Faster R-CNN). Medians of N runs (default 3) of
#   the wall time and of the CPU time (user + sys; /usr/bin/time, Debian package time).
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds=20
repeat=3
dir=/tmp/uni_nav_bench_anonymize
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --repeat) repeat="$2"; shift 2 ;;
    --dir) dir="$2"; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "bench_anonymize.sh: unknown option '$1'" >&2; exit 64 ;;
  esac
done
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
bin="$UNI_NAV_BUILD/devel/lib/uni_nav"
mkdir -p "$dir"
rec="$dir/rec_${seconds}s.mcap"
if [ ! -f "$rec" ]; then
  echo "[bench] uni_synth: $seconds s recording at 1280x720 -> $rec"
  "$bin/uni_synth" --out "$rec" --duration "$seconds" --render-scale 0.125 --pedestrians --no-tum --quiet
fi
[ -f "$dir/models/center_box.pt" ] || /usr/bin/python3 "$here/test/privacy/make_egoblur_test_models.py" "$dir/models" >/dev/null
frames=$(( $(printf '%.0f' "$(echo "$seconds * 30" | bc)") ))
median() { sort -g | awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2}'; }
# Wall time and CPU time (user + sys: what the frames cost when the machine is shared); medians.
timeit() {  # label, command...
  local label="$1"; shift
  local ws=() cs=()
  for _ in $(seq "$repeat"); do
    /usr/bin/time -f "%e %U %S" -o "$dir/time.txt" "$@" >/dev/null 2>&1 || { echo "[bench] $label failed: $*" >&2; exit 1; }
    read -r e u s < "$dir/time.txt"
    ws+=("$e")
    cs+=("$(echo "$u + $s" | bc)")
  done
  local w c
  w=$(printf '%s\n' "${ws[@]}" | median)
  c=$(printf '%s\n' "${cs[@]}" | median)
  printf '%-44s wall %7.2f s (%6.1f frames/s)   cpu %7.2f s (%6.1f frames per cpu-s)\n' "$label" "$w" \
    "$(echo "$frames / $w" | bc -l)" "$c" "$(echo "$frames / $c" | bc -l)" >&2
  echo "$c"
}
echo "[bench] $frames RGB frames at 1280x720, median of $repeat runs, $(nproc) cores"
base=$(timeit "baseline: uni_mcap validate" "$bin/uni_mcap" validate "$rec" --quiet)
out="$dir/out.mcap"
c1=$(timeit "cascades, every frame" "$bin/uni_anonymize" "$rec" "$out" --quiet)
c3=$(timeit "cascades, every 3rd frame" "$bin/uni_anonymize" "$rec" "$out" --quiet --detect-every 3 --hold 2 \
  --max-gap 3)
eb=$(timeit "EgoBlur path (test module, all re-encoded)" "$bin/uni_anonymize" "$rec" "$out" --quiet \
  --face-model "$dir/models/center_box.pt" --no-plates --threads 1)
echo "[bench] cpu time against the baseline (reading alone): cascades $(echo "$c1 / $base" | bc -l | cut -c1-5)x," \
  "every 3rd $(echo "$c3 / $base" | bc -l | cut -c1-5)x, EgoBlur path $(echo "$eb / $base" | bc -l | cut -c1-5)x"
rm -f "$out"
