#!/usr/bin/env python3
"""Checks the uni_mcap command line on the @mcap/core fixtures: every command, its output and its exit status.
Usage: check_uni_mcap_cli.py UNI_MCAP FIXTURE_DIR"""
import json
import os
import subprocess
import sys
import tempfile

tool, fx = sys.argv[1], sys.argv[2]
failures = []


def run(*args, expect=0):
    p = subprocess.run([tool] + list(args), capture_output=True, text=True, timeout=120)
    if p.returncode != expect:
        failures.append("uni_mcap %s: exit %d, expected %d\n%s%s" % (" ".join(args), p.returncode, expect,
                                                                      p.stdout[-2000:], p.stderr[-2000:]))
    return p


def check(cond, what):
    if not cond:
        failures.append(what)


def f(name):
    return os.path.join(fx, name)


out = run("--help").stdout
for cmd in ("info", "cat", "validate", "recover", "compress"):
    check(cmd in out, "--help lists " + cmd)
run("info", "--help")
run(expect=64)
run("frobnicate", expect=64)
run("cat", f("chunked_zstd.mcap"), "--limit", "x", expect=64)

out = run("info", f("chunked_zstd.mcap")).stdout
check("messages:    300" in out, "info shows the message count:\n" + out)
check("/camera/color/image_raw/compressed" in out and "foxglove.CompressedImage" in out, "info lists channels")
check("zstd: 9 chunks" in out, "info shows the chunks:\n" + out)
check("attachments: 2" in out and "metadata:    2" in out, "info shows attachments and metadata")
j = json.loads(run("info", f("chunked_lz4.mcap"), "--json").stdout)
check(j["messages"] == 300 and j["chunks"]["lz4"]["chunks"] == 9, "info --json")
check(abs(sum(c["messages"] for c in j["channels"]) - 300) == 0, "info --json channel counts")
out = run("info", f("truncated_mid_chunk.mcap")).stdout
check("rebuilt by scanning" in out and "damage:" in out, "info on a damaged file says so:\n" + out)

# cat: decoded JSON lines, filters, limit.
lines = run("cat", f("chunked_zstd.mcap"), "--topics", "/imu", "--limit", "5").stdout.splitlines()
check(len(lines) == 5, "cat --limit 5 gives 5 lines, got %d" % len(lines))
for line in lines:
    m = json.loads(line)
    check(m["topic"] == "/imu" and "message" in m and "angular_velocity" in m["message"], "cat decodes json: " + line)
times = [json.loads(line)["log_time"] for line in run("cat", f("chunked_zstd.mcap")).stdout.splitlines()]
check(len(times) == 300 and times == sorted(times), "cat: all 300 messages in log-time order")
sel = run("cat", f("chunked_zstd.mcap"), "--start", "1700000001", "--end", "1700000002").stdout.splitlines()
check(sel and all(1700000001000000000 <= json.loads(x)["log_time"] < 1700000002000000000 for x in sel),
      "cat --start/--end")
pb = [json.loads(x) for x in run("cat", f("protobuf_nodeps.mcap")).stdout.splitlines()]
check(len(pb) == 12 and all("message" in m for m in pb), "cat decodes protobuf without dependency lists")
ros = [json.loads(x) for x in run("cat", f("ros1.mcap"), "--topics", "/imu/data").stdout.splitlines()]
check(ros and "orientation" in ros[0]["message"], "cat decodes ros1")
raw = json.loads(run("cat", f("ros1.mcap"), "--raw", "--limit", "1").stdout)
check("data_base64" in raw and "message" not in raw, "cat --raw")

# validate: distinct exit codes.
run("validate", f("chunked_none.mcap"), expect=0)
run("validate", f("private_opcodes.mcap"), expect=0)
p = run("validate", f("bad_chunk_crc.mcap"), expect=1)
check("offset 7564 (Chunk)" in p.stderr and "CRC" in p.stderr, "validate names the bad chunk:\n" + p.stderr)
run("validate", f("truncated_after_chunk.mcap"), expect=1)
run("validate", f("truncated_header.mcap"), expect=2)
run("validate", f("does_not_exist.mcap"), expect=2)
with tempfile.TemporaryDirectory() as tmp:
    text = os.path.join(tmp, "notes.txt")
    with open(text, "w") as t:
        t.write("this is not an mcap file\n")
    run("validate", text, expect=2)
    run("info", text, expect=2)

    # recover: a valid indexed file with every complete message; kept/lost counts.
    rec = os.path.join(tmp, "recovered.mcap")
    out = run("recover", f("truncated_mid_chunk.mcap"), rec).stdout
    check("kept 27 messages" in out, "recover reports kept: " + out)
    run("validate", rec, expect=0)
    check(not os.path.exists(rec + ".partial"), "no .partial left after a clean close")
    out = run("recover", f("bad_chunk_crc.mcap"), rec).stdout
    check("kept 266 messages" in out and "lost 34 messages" in out, "recover reports kept and lost: " + out)
    run("validate", rec, expect=0)
    run("recover", text, rec + "2", expect=2)

    # compress: other compression and chunk size, same messages.
    lz = os.path.join(tmp, "lz4.mcap")
    run("compress", f("chunked_zstd.mcap"), lz, "--compression", "lz4", "--chunk-size", "2000")
    run("validate", lz, expect=0)
    j = json.loads(run("info", lz, "--json").stdout)
    check(j["messages"] == 300 and "lz4" in j["chunks"] and j["chunks"]["lz4"]["chunks"] > 9, "compress to lz4")
    a = [json.loads(x) for x in run("cat", f("chunked_zstd.mcap"), "--raw").stdout.splitlines()]
    b = [json.loads(x) for x in run("cat", lz, "--raw").stdout.splitlines()]
    key = lambda m: (m["log_time"], m["channel_id"], m["sequence"], m["data_base64"])
    check(sorted(map(key, a)) == sorted(map(key, b)), "compress keeps every message")
    run("compress", f("chunked_zstd.mcap"), lz, "--compression", "brotli", expect=64)

if failures:
    print("%d failure(s):" % len(failures))
    for x in failures:
        print(" -", x)
    sys.exit(1)
print("uni_mcap CLI: all checks passed")
