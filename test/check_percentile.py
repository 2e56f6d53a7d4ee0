#!/usr/bin/env python3
"""scripts/uni_nav_stats.percentile is the project's one percentile (include/uni_nav/percentile.h): linear
interpolation, numpy.percentile's default. Checked against numpy on random samples and against the values the C++
unit test (chain_latency_test) pins; p50 equals statistics.median. Usage: check_percentile.py SOURCE_DIR"""
import math
import os
import random
import statistics
import sys

import numpy

sys.path.insert(0, os.path.join(sys.argv[1], "scripts"))
from uni_nav_stats import percentile  # noqa: E402

failures = []
rng = random.Random(1)
for n in (1, 2, 3, 10, 101, 1000):
    values = [rng.expovariate(1.0) for _ in range(n)]
    for q in (0.0, 0.1, 0.5, 0.9, 0.99, 1.0):
        ours, ref = percentile(values, q), float(numpy.percentile(values, 100 * q))
        if abs(ours - ref) > 1e-12 * max(1.0, abs(ref)):
            failures.append("n=%d q=%g: %r, numpy %r" % (n, q, ours, ref))
    if abs(percentile(values, 0.5) - statistics.median(values)) > 1e-12:
        failures.append("n=%d: p50 is not the median" % n)
# The values chain_latency_test pins for the C++ function.
for values, q, expect in (([4, 1, 3, 2], 0.5, 2.5), ([4, 1, 3, 2], 0.99, 3.97), ([7], 0.99, 7.0),
                          ([3, 1, 2], 0.0, 1.0), ([3, 1, 2], 1.0, 3.0), (list(range(1, 11)), 0.9, 9.1)):
    if abs(percentile(values, q) - expect) > 1e-12:
        failures.append("%r q=%g: %r, expected %r" % (values, q, percentile(values, q), expect))
if not math.isnan(percentile([], 0.5)):
    failures.append("no values: not NaN")
for f in failures:
    print("FAIL:", f)
print("check_percentile: %d failures" % len(failures))
sys.exit(1 if failures else 0)
