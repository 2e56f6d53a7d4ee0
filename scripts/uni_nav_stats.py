"""The project's one percentile definition for its Python tools and benchmarks: the same function as the C++
uni_nav::percentile (include/uni_nav/percentile.h), linear interpolation between the closest ranks (numpy.percentile's
default, Hyndman & Fan type 7): sorted v[0..n-1], position h = q * (n - 1), v[floor h] + frac(h) * (v[floor h + 1] -
v[floor h]). p50 is statistics.median."""
import math


def percentile(values, q):
    """The q-quantile (q in [0, 1], clamped) of unsorted values; NaN when there are none."""
    v = sorted(values)
    if not v:
        return float("nan")
    h = min(max(q, 0.0), 1.0) * (len(v) - 1)
    lo = int(math.floor(h))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (h - lo) * (v[hi] - v[lo])
