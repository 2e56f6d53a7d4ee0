#!/usr/bin/env bash
# mcap_to_bag benchmark: throughput (recorded hours per wall-clock hour) and peak memory on synthetic recordings of
# several lengths (memory must not grow with the length), against a baseline in the same run: `uni_mcap validate`
# of the same file (reads, decompresses and CRC-checks every chunk: the cost of reading alone).
# Usage: scripts/bench_mcap_to_bag.sh [--durations "60 600 3600"] [--dir DIR] [--repeat N] [--keep]
#   Recordings (uni_synth --audio --pedestrians, RGB ray cast at 1/8 size and resized to 1280x720, all sensor streams
#   at full size and rate) are made in DIR (default /tmp/uni_nav_bench) once and reused; an hour is about 11 GB and
#   takes about 15 min to make. Each conversion runs N times (default 3; 1 for recordings over 20 min); medians.
#   Needs a build (scripts/setup.sh) and /usr/bin/time (Debian package time).
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
durations="60 600 3600"
dir=/tmp/uni_nav_bench
repeat=3
keep=0
while [ $# -gt 0 ]; do
  case "$1" in
    --durations) durations="$2"; shift 2 ;;
    --dir) dir="$2"; shift 2 ;;
    --repeat) repeat="$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) echo "bench_mcap_to_bag.sh: unknown option '$1'" >&2; exit 64 ;;
  esac
done
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
bin="$UNI_NAV_BUILD/devel/lib/uni_nav"
[ -x /usr/bin/time ] || { echo "bench_mcap_to_bag.sh: needs /usr/bin/time (apt-get install time)" >&2; exit 1; }
mkdir -p "$dir"
results="$dir/results.tsv"
: > "$results"
for d in $durations; do
  rec="$dir/rec_${d}s.mcap"
  if [ ! -f "$rec" ]; then
    echo "[bench] uni_synth: $d s recording -> $rec"
    "$bin/uni_synth" --out "$rec" --duration "$d" --render-scale 0.125 --audio --pedestrians --no-tum
  fi
  n=$repeat
  [ "$d" -gt 1200 ] && n=1
  for i in $(seq "$n"); do
    /usr/bin/time -f "%e %M" -o "$dir/time.txt" "$bin/uni_mcap" validate "$rec" > /dev/null
    read -r vs vk < "$dir/time.txt"
    /usr/bin/time -f "%e %M" -o "$dir/time.txt" "$bin/mcap_to_bag" "$rec" "$dir/out.bag" --quiet > "$dir/convert.log"
    read -r cs ck < "$dir/time.txt"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$d" "$i" "$(stat -c %s "$rec")" "$(stat -c %s "$dir/out.bag")" \
      "$vs" "$vk" "$cs" "$ck" >> "$results"
    echo "[bench] $d s run $i: validate $vs s ($vk KiB), mcap_to_bag $cs s ($ck KiB)"
  done
  [ "$keep" = 1 ] || rm -f "$dir/out.bag"
done
/usr/bin/python3 - "$results" <<'PY'
import collections, statistics, sys
rows = collections.defaultdict(list)
for line in open(sys.argv[1]):
    d, i, mb, bb, vs, vk, cs, ck = line.split()
    rows[int(d)].append((int(mb), int(bb), float(vs), int(vk), float(cs), int(ck)))
print("%9s %10s %10s %5s %12s %12s %14s %9s %12s" % ("recorded", "MCAP GB", "bag GB", "runs", "validate s",
      "convert s", "rec h / wall h", "vs valid.", "peak RSS MiB"))
for d, r in sorted(rows.items()):
    vs = statistics.median(x[2] for x in r)
    cs = statistics.median(x[4] for x in r)
    rss = max(x[5] for x in r) / 1024.0
    print("%8ds %10.2f %10.2f %5d %12.1f %12.1f %14.1f %8.2fx %12.0f" % (
        d, r[0][0] / 1e9, r[0][1] / 1e9, len(r), vs, cs, d / cs, cs / vs, rss))
PY
