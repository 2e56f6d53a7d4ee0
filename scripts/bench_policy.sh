#!/usr/bin/env bash
# Per-step policy latency: the C++ path (uni_policy_bench) against a Python loop doing what the reference
# navigate.py does (scripts/bench_policy_reference.py), on the same weights (the random-initialised models made at
# build time), the same torch (Debian's 1.13), the same threads, in the same run; GNM, ViNT and NoMaD, one goal and a
# topological-map window of 9 nodes. Rounds are interleaved (C++, reference 1 thread, reference T threads, C++ with
# NoMaD's per-step predict_noise; then again), so a load change hits every side alike; per case it prints the median
# of each side over the rounds, and the median (and range) of the per-round ratios C++ / faster reference.
# usage: scripts/bench_policy.sh [--threads T] [--steps N] [--rounds R] [--models DIR] [--model gnm|vint|nomad]...
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
threads=2; steps=30; rounds=3; models=""; only=()
while [ $# -gt 0 ]; do
  case "$1" in
    --threads) threads="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --rounds) rounds="$2"; shift 2 ;;
    --models) models="$2"; shift 2 ;;
    --model) only+=("$2"); shift 2 ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "bench_policy.sh: unknown option '$1' (--help)" >&2; exit 64 ;;
  esac
done
[ ${#only[@]} -gt 0 ] || only=(gnm vint nomad)
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
models="${models:-$UNI_NAV_BUILD/devel/share/uni_nav/models}"
bench="$UNI_NAV_BUILD/devel/lib/uni_nav/uni_policy_bench"
# One BLAS thread under torch's threads, for both sides (2 x 2 threads on 2 cores doubles the latency). The C++
# path runs T batch workers x 1 intra-op thread; the reference runs with torch.set_num_threads(1) and (T), and the
# faster of the two is the baseline.
export OPENBLAS_NUM_THREADS=1
echo "bench_policy: torch $(/usr/bin/python3 -c 'import torch; print(torch.__version__)'), $threads threads (C++: $threads batch workers x 1 intra-op thread; reference: the faster of 1 and $threads intra-op threads), OPENBLAS_NUM_THREADS=1, $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $steps steps per case, $rounds interleaved rounds"
results=$(mktemp)
trap 'rm -f "$results"' EXIT
for m in "${only[@]}"; do
  for c in single topomap; do
    for r in $(seq "$rounds"); do
      cpp=$("$bench" --model "$models/${m}_random.pt" --case "$c" --steps "$steps" --threads "$threads" \
            --workers "$threads" --json | tail -1)
      ref1=$(/usr/bin/python3 "$here/scripts/bench_policy_reference.py" --model "$models/${m}_random.pt" \
             --case "$c" --steps "$steps" --threads 1 | tail -1)
      refn=$(/usr/bin/python3 "$here/scripts/bench_policy_reference.py" --model "$models/${m}_random.pt" \
             --case "$c" --steps "$steps" --threads "$threads" | tail -1)
      plain=null
      if [ "$m" = nomad ]; then
        plain=$("$bench" --model "$models/${m}_random.pt" --case "$c" --steps "$steps" --threads "$threads" \
                --workers "$threads" --film off --optimize off --json | tail -1)
      fi
      echo "{\"model\": \"$m\", \"case\": \"$c\", \"round\": $r, \"cpp\": $cpp, \"ref1\": $ref1, \"refn\": $refn, \"plain\": $plain}" >> "$results"
      echo "  $m $c round $r done" >&2
    done
  done
done
/usr/bin/python3 - "$results" "$threads" "$here/scripts" <<'PY'
import json, sys
sys.path.insert(0, sys.argv[3])
from uni_nav_stats import percentile  # the project's one percentile definition
rows = [json.loads(l) for l in open(sys.argv[1])]
threads = sys.argv[2]


def median(v):
    return percentile(v, 0.5)

print("%-6s %-8s %9s %10s %10s %13s %8s %13s" % ("model", "case", "C++ ms", "ref 1t ms", "ref %st ms" % threads,
                                                 "ratio (range)", "C++ Hz", "NoMaD plain"))
seen = []
for r in rows:
    key = (r["model"], r["case"])
    if key in seen:
        continue
    seen.append(key)
    rs = [x for x in rows if (x["model"], x["case"]) == key]
    cpp = [x["cpp"]["median_ms"] for x in rs]
    r1 = [x["ref1"]["median_ms"] for x in rs]
    rn = [x["refn"]["median_ms"] for x in rs]
    ratios = [x["cpp"]["median_ms"] / min(x["ref1"]["median_ms"], x["refn"]["median_ms"]) for x in rs]
    plain = ""
    if rs[0]["plain"]:
        pr = [x["plain"]["median_ms"] / min(x["ref1"]["median_ms"], x["refn"]["median_ms"]) for x in rs]
        plain = "%.2f (%.0f ms)" % (median(pr), median([x["plain"]["median_ms"] for x in rs]))
    print("%-6s %-8s %9.1f %10.1f %10.1f %5.2f (%.2f-%.2f) %8.1f %13s" % (
        key[0], key[1], median(cpp), median(r1), median(rn), median(ratios), min(ratios), max(ratios),
        1000.0 / median(cpp), plain))
print("ratio: per round, C++ median / the faster reference median; the column is the median over rounds (min-max).")
print("NoMaD plain: the C++ path with predict_noise at every denoising step and no freezing (--film off "
      "--optimize off), its ratio and median.")
PY
