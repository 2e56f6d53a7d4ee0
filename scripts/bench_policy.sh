#!/usr/bin/env bash
# Per-step policy latency: the C++ path (uni_policy_bench) against a Python loop doing what the reference
# navigate.py does (scripts/bench_policy_reference.py), on the same weights (the random-initialised models made at
# build time), the same torch (Debian's 1.13), the same threads, in the same run; GNM, ViNT and NoMaD, one goal and a
# topological-map window of 9 nodes. Prints medians and ratios (C++ / reference).
# usage: scripts/bench_policy.sh [--threads T] [--steps N] [--models DIR]
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
threads=2; steps=30; models=""
while [ $# -gt 0 ]; do
  case "$1" in
    --threads) threads="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --models) models="$2"; shift 2 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "bench_policy.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
# shellcheck source=scripts/env.sh
source "$here/scripts/env.sh"
models="${models:-$UNI_NAV_BUILD/devel/share/uni_nav/models}"
bench="$UNI_NAV_BUILD/devel/lib/uni_nav/uni_policy_bench"
# One BLAS thread under torch's threads, for both sides (2 x 2 threads on 2 cores doubles the latency). The C++
# path runs T batch workers x 1 intra-op thread; the reference runs with torch.set_num_threads(1) and (T), and the
# faster of the two is the baseline.
export OPENBLAS_NUM_THREADS=1
echo "bench_policy: torch $(/usr/bin/python3 -c 'import torch; print(torch.__version__)'), $threads threads (C++: $threads batch workers x 1 intra-op thread; reference: the faster of 1 and $threads intra-op threads), OPENBLAS_NUM_THREADS=1, $(nproc) cores, $steps steps per case"
printf "%-6s %-8s %10s %10s %10s %8s %8s\n" model case "C++ ms" "ref 1t ms" "ref ${threads}t ms" ratio "C++ Hz"
for m in gnm vint nomad; do
  for c in single topomap; do
    cpp=$("$bench" --model "$models/${m}_random.pt" --case "$c" --steps "$steps" --threads "$threads" \
          --workers "$threads" --json | tail -1)
    ref1=$(/usr/bin/python3 "$here/scripts/bench_policy_reference.py" --model "$models/${m}_random.pt" --case "$c" \
           --steps "$steps" --threads 1 | tail -1)
    refn=$(/usr/bin/python3 "$here/scripts/bench_policy_reference.py" --model "$models/${m}_random.pt" --case "$c" \
           --steps "$steps" --threads "$threads" | tail -1)
    /usr/bin/python3 - "$m" "$c" "$cpp" "$ref1" "$refn" <<'PY'
import json, sys
m, c = sys.argv[1], sys.argv[2]
cpp, r1, rn = (json.loads(a) for a in sys.argv[3:6])
a, b1, bn = cpp["median_ms"], r1["median_ms"], rn["median_ms"]
print("%-6s %-8s %10.1f %10.1f %10.1f %8.2f %8.1f" % (m, c, a, b1, bn, a / min(b1, bn), 1000.0 / a))
PY
  done
done
