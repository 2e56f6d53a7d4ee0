#!/usr/bin/env python3
"""The committed scenario bags under test/data are exactly what scripts/make_scenario_bags.py writes (so the script
that made them is the one in the tree, and nobody edited a bag by hand). Exits 1 on a difference."""
import filecmp
import os
import subprocess
import sys
import tempfile

here = os.path.dirname(os.path.abspath(__file__))
data = os.path.join(here, "data")
script = os.path.join(here, "..", "scripts", "make_scenario_bags.py")
with tempfile.TemporaryDirectory() as out:
    subprocess.run([sys.executable, script, "--out", out], check=True, stdout=subprocess.DEVNULL)
    written = sorted(f for f in os.listdir(out) if f.endswith(".bag"))
    committed = sorted(f for f in os.listdir(data) if f.endswith(".bag"))
    if written != committed:
        sys.exit("bag sets differ: script writes %s, test/data has %s" % (written, committed))
    bad = [f for f in written if not filecmp.cmp(os.path.join(out, f), os.path.join(data, f), shallow=False)]
    if bad:
        sys.exit("regenerated bags differ from test/data: %s (run scripts/make_scenario_bags.py and commit)" % bad)
print("%d scenario bags reproduced byte for byte" % len(written))
