#!/usr/bin/env bash
# MCAP read benchmark, all variants in one run on the same file: uni_nav readers, raw zstd decompression of the same
# chunks (the limit) and @mcap/core's McapIndexedReader (Node.js). Prints medians and ratios.
# Usage: scripts/bench_mcap.sh [FILE (default /tmp/uni_nav_bench.mcap, generated if missing)] [REPEAT (default 7)]
# Needs a build (scripts/setup.sh --tests, for the npm packages).
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,5p' "$0"; exit 0 ;; esac
file="${1:-/tmp/uni_nav_bench.mcap}"
repeat="${2:-7}"
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
bench="$UNI_NAV_BUILD/devel/lib/uni_nav/uni_mcap_bench"
[ -f "$file" ] || "$bench" generate "$file" --mb 600
ours=$("$bench" read "$file" --repeat "$repeat")
echo "$ours"
core=$(cd "$here/test/mcap/js" && node bench_read.mjs "$file" --repeat "$repeat")
/usr/bin/python3 - "$core" <<'PY' "$ours"
import json, statistics, sys
core = json.loads(sys.argv[1])
ours = sys.argv[2]
t = statistics.median(core["seconds_per_run"])
mb = core["uncompressed_bytes"] / 1e6
print("%-55s %9.4f %10.0f %12.0f" % ("@mcap/core McapIndexedReader (Node %s), CRC verified" % core["node"], t, mb / t,
                                      core["messages"] / t))
print("  runs:", " ".join("%.4f" % x for x in core["seconds_per_run"]))
for line in ours.splitlines():
    if line.startswith("uni_nav") or line.startswith("raw zstd"):
        name = line[:55].strip()
        secs = float(line[55:].split()[0])
        print("ratio %-55s %5.1fx faster than @mcap/core" % (name, t / secs))
PY
