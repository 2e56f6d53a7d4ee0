#!/usr/bin/env bash
# Fuzz the MCAP reader and decoders with libFuzzer (clang, ASan + UBSan), starting from the committed seed corpus
# test/fuzz/corpus. Usage: scripts/fuzz_mcap.sh [--phone|--websocket] [SECONDS (default 600)] [extra libFuzzer flags...]
# --phone fuzzes the phone stream parser and session instead (seeds test/fuzz/phone_corpus); --websocket the phone's
# WebSocket transport: HTTP request head and RFC 6455 frames (seeds test/fuzz/websocket_corpus).
# Findings go to catkin_build_fuzz/findings/; the growing corpus to catkin_build_fuzz/corpus/ (phone: phone_corpus/).
set -eo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,7p' "$0"; exit 0 ;; esac
target=mcap_fuzzer corpus=corpus max_len=65536
if [ "${1:-}" = "--phone" ]; then target=phone_fuzzer corpus=phone_corpus max_len=16384; shift; fi
if [ "${1:-}" = "--websocket" ]; then target=websocket_fuzzer corpus=websocket_corpus max_len=16384; shift; fi
seconds="${1:-600}"; shift || true
export PATH="/usr/bin:/bin:$PATH"
if ! command -v clang++ >/dev/null || [ ! -d /usr/lib/llvm-14/lib/clang ] || ! ls /usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
  apt-get install -y --no-install-recommends clang-14 libclang-rt-14-dev >/dev/null
fi
build="$here/catkin_build_fuzz"
cmake -S "$here" -B "$build" -DUNI_NAV_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" -j2 --target "$target"
mkdir -p "$build/$corpus" "$build/findings"
cp -n "$here"/test/fuzz/$corpus/* "$build/$corpus/" 2>/dev/null || true
cd "$build/findings"
exec "$build/$target" "$build/$corpus" -max_total_time="$seconds" -max_len="$max_len" -rss_limit_mb=2048 \
  -print_final_stats=1 "$@"
