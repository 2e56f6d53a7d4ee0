#!/usr/bin/env python3
"""The chair-side build (-DUNI_NAV_CHAIR_SIDE=ON) neither found nor links LibTorch, OpenCV, OpenSSL or protobuf.

Usage: check_chair_side.py BUILD_DIR DEVEL_DIR
- BUILD_DIR/CMakeCache.txt: no Torch, OpenCV, OpenSSL or Protobuf package was looked up (their cache entries are
  absent or NOTFOUND);
- every ELF executable and shared library below DEVEL_DIR/lib (the nodes, the libraries, the unit tests): `ldd` lists
  none of libtorch*, libc10*, libopencv*, libssl*, libcrypto*, libprotobuf*.
Prints the files checked and their total size (the chair-side build's footprint)."""
import os
import re
import subprocess
import sys

FORBIDDEN = re.compile(r"^\s*(libtorch|libc10|libopencv|libssl|libcrypto|libprotobuf)[^ ]*", re.M)
CACHE_KEYS = re.compile(r"^(Torch_DIR|TORCH_LIBRARY|OpenCV_DIR|OPENSSL_[A-Z_]*|Protobuf_[A-Z_]*|protobuf_DIR)"
                        r"(:[A-Z]+)?=(.*)$", re.M)


def is_elf(path):
    try:
        with open(path, "rb") as f:
            return f.read(4) == b"\x7fELF"
    except OSError:
        return False


def main():
    build, devel = sys.argv[1], sys.argv[2]
    problems = []
    cache = open(os.path.join(build, "CMakeCache.txt")).read()
    if "UNI_NAV_CHAIR_SIDE:BOOL=ON" not in cache:
        problems.append("%s is not a chair-side build (UNI_NAV_CHAIR_SIDE is not ON)" % build)
    for key, _, value in CACHE_KEYS.findall(cache):
        if value and not value.endswith("NOTFOUND"):
            problems.append("CMakeCache.txt: %s=%s (a laptop-side package was found)" % (key, value))
    elfs = []
    for root, _, files in os.walk(os.path.join(devel, "lib")):
        for f in files:
            p = os.path.join(root, f)
            if not os.path.islink(p) and is_elf(p):
                elfs.append(p)
    if not any(os.path.basename(p) == "deadman_mux_node" for p in elfs):
        problems.append("no deadman_mux_node below %s/lib: nothing was built?" % devel)
    size = 0
    for p in sorted(elfs):
        size += os.path.getsize(p)
        out = subprocess.run(["ldd", p], capture_output=True, text=True).stdout
        bad = sorted(set(m.group(0).strip() for m in FORBIDDEN.finditer(out)))
        if bad:
            problems.append("%s links %s" % (os.path.relpath(p, devel), ", ".join(bad)))
    print("check_chair_side: %d ELF files below %s/lib, %.1f MB in all" % (len(elfs), devel, size / 1e6))
    for p in problems:
        print("  " + p)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
