#!/usr/bin/env bash
# MCAP partial-summary benchmark (issue 17), every figure from one run on the same file:
#  1. the extra cost of a file whose summary lacks groups: open + read of FILE vs the same data without a chunk index,
#     and without chunk index, schemas, channels and statistics (uni_mcap_bench read --also; medians, in one process);
#  2. with BASELINE_BUILD (a catkin build of another revision, e.g. main's): the read of the complete-summary FILE by
#     the baseline's uni_mcap_bench and by this build's, ROUNDS times alternately (median of the per-round medians and
#     the ratio after / before; each also as a share of raw zstd decompression measured in the same process), and
#     `uni_mcap info FILE` (open + summary, a process per run; median of 21) by both.
# Usage: scripts/bench_mcap_partial.sh [FILE (default /tmp/uni_nav_bench_partial.mcap, 300 MB, generated if missing)]
#                                      [REPEAT (default 5)] [BASELINE_BUILD (catkin build folder)] [ROUNDS (default 3)]
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,10p' "$0"; exit 0 ;; esac
file="${1:-/tmp/uni_nav_bench_partial.mcap}"
repeat="${2:-5}"
baseline="${3:-}"
rounds="${4:-3}"
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
bin="$UNI_NAV_BUILD/devel/lib/uni_nav"
[ -f "$file" ] || "$bin/uni_mcap_bench" generate "$file" --mb 300 >&2
nochx="${file%.mcap}.nochx.mcap"
bare="${file%.mcap}.bare.mcap"
"$bin/uni_mcap_bench" partial "$file" "$nochx" --drop ChunkIndex >&2
"$bin/uni_mcap_bench" partial "$file" "$bare" --drop ChunkIndex,Channel,Schema,Statistics >&2

echo "== 1. partial summaries (this build)"
"$bin/uni_mcap_bench" read "$file" --repeat "$repeat" --also "$nochx" | grep -E '^(file|--also|uni_nav open)'
"$bin/uni_mcap_bench" read "$file" --repeat "$repeat" --also "$bare" | grep -E '^(--also|uni_nav open)'

[ -n "$baseline" ] || exit 0
echo "== 2. complete summary: $baseline (before) vs $UNI_NAV_BUILD (after), $rounds rounds alternately"
line="uni_nav IndexedReader, log-time order, CRC verified"
results=()
for ((i = 0; i < rounds; ++i)); do
  # The baseline binary with its own libraries (env.sh's LD_LIBRARY_PATH names this build's).
  b=$(env -u LD_LIBRARY_PATH "$baseline/devel/lib/uni_nav/uni_mcap_bench" read "$file" --repeat "$repeat" | grep -E "^$line ")
  a=$("$bin/uni_mcap_bench" read "$file" --repeat "$repeat" | grep -E "^$line ")
  results+=("before ${b:55}" "after ${a:55}")
done
# Median of 21 runs of `uni_mcap info FILE` (seconds).
timing_py='
import statistics, subprocess, sys, time
t = []
for _ in range(21):
    a = time.perf_counter()
    subprocess.run(sys.argv[1:], stdout=subprocess.DEVNULL, check=True)
    t.append(time.perf_counter() - a)
print("%.4f" % statistics.median(t))'
info_before=$(env -u LD_LIBRARY_PATH /usr/bin/python3 -c "$timing_py" "$baseline/devel/lib/uni_nav/uni_mcap" info "$file")
info_after=$(/usr/bin/python3 -c "$timing_py" "$bin/uni_mcap" info "$file")
/usr/bin/python3 - "$info_before" "$info_after" "${results[@]}" <<'PY'
import statistics, sys
info_b, info_a = float(sys.argv[1]), float(sys.argv[2])
runs = {"before": [], "after": []}
for r in sys.argv[3:]:
    who, secs, mbs, msgs, vs = r.split()
    runs[who].append((float(secs), float(vs.rstrip("%"))))
for who in ("before", "after"):
    print("%-6s IndexedReader read, CRC verified: per-round medians %s s; median %.4f s, %.1f%% of raw zstd speed" % (
        who, " ".join("%.4f" % s for s, _ in runs[who]), statistics.median(s for s, _ in runs[who]),
        statistics.median(v for _, v in runs[who])))
b = statistics.median(s for s, _ in runs["before"])
a = statistics.median(s for s, _ in runs["after"])
print("ratio after / before (read): %.3f" % (a / b))
print("uni_mcap info (process, median of 21): before %.4f s, after %.4f s, ratio %.3f" % (info_b, info_a, info_a / info_b))
PY
