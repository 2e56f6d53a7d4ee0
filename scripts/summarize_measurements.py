#!/usr/bin/env python3
"""Summarise the latencies the rostests measured (JSON lines written by test/rostest/chain_recorder.py).

Usage: summarize_measurements.py FILE [FILE ...]   (median and max per kind, in ms and cycles)"""
import collections
import json
import statistics
import sys


def main(paths):
    if not paths or paths[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    rows = []
    for p in paths:
        try:
            with open(p) as f:
                rows += [json.loads(line) for line in f if line.strip()]
        except FileNotFoundError:
            print("no measurements in %s" % p)
    by_kind = collections.defaultdict(list)
    for r in rows:
        by_kind[r["kind"]].append(r)
    if by_kind:
        print("measured by the rostests:")
    for kind, rs in sorted(by_kind.items()):
        parts = []
        for key in ("latency_ms", "cycles", "joy_per_2s", "error_ms"):
            vals = [r[key] for r in rs if key in r]
            if vals:
                fmt = "%s median %.2f max %.2f" if key == "error_ms" else "%s median %.1f max %.1f"
                parts.append(fmt % (key, statistics.median(vals), max(vals)))
        print("  %-26s n=%-3d %s" % (kind, len(rs), ", ".join(parts)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
