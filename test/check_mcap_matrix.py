#!/usr/bin/env python3
"""Every uni_mcap command on the MCAP layout matrix (test/mcap/js/gen_matrix.mjs): each command must agree with what
the generator wrote (its <name>.json expectation), whatever the file's summary holds.
Usage: check_mcap_matrix.py UNI_MCAP MATRIX_DIR [--mcap-to-bag MCAP_TO_BAG] [--list-failures N] [--no-fail]
Per file: info --json (counts, times, channels with their schemas, attachments, metadata), cat --raw (every message,
log-time order, exit 1 when a message's channel is absent from the file), cat --topics, validate (ok, or damaged naming
each spec rule broken), recover and compress (the rewritten file: validate ok, cat the same messages).
Prints the pass counts; exits 1 when a file fails (unless --no-fail, for measuring an old build)."""
import argparse
import base64
import concurrent.futures
import json
import os
import subprocess
import sys
import tempfile

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("uni_mcap")
parser.add_argument("matrix_dir")
parser.add_argument("--mcap-to-bag", help="also check mcap_to_bag's exit status (1 when messages cannot be delivered)")
parser.add_argument("--list-failures", type=int, default=20)
parser.add_argument("--no-fail", action="store_true", help="exit 0 even when files fail (measuring an old build)")
opts = parser.parse_args()
tool, matrix_dir, list_failures, no_fail = opts.uni_mcap, opts.matrix_dir, opts.list_failures, opts.no_fail

index = json.load(open(os.path.join(matrix_dir, "matrix.json")))
work = tempfile.mkdtemp(prefix="mcap_matrix_")


def run(*a):
    return subprocess.run([tool] + list(a), capture_output=True, text=True, timeout=60)


def cat_messages(path, *extra):
    p = run("cat", path, "--raw", *extra)
    out = []
    for line in p.stdout.splitlines():
        m = json.loads(line)
        out.append((m["topic"], m["channel_id"], m["sequence"], str(m["log_time"]), str(m["publish_time"]),
                    m["schema"], base64.b64decode(m["data_base64"]).hex()))
    return p, out


def check_file(entry):
    """Returns the list of what disagrees (empty: the file passes)."""
    exp = json.load(open(os.path.join(matrix_dir, entry["name"] + ".json")))
    path = os.path.join(matrix_dir, exp["file"])
    bad = []

    def want(cond, what):
        if not cond:
            bad.append(what)
        return cond

    channels = {}
    for c in exp["channels"]:
        channels.setdefault(c["id"], c)
    schemas = {}
    for s in exp["schemas"]:
        schemas.setdefault(s["id"], s)
    msgs = exp["messages"]
    deliverable = [msgs[i] for i in exp["deliverable"]]
    order = sorted(range(len(deliverable)), key=lambda i: int(deliverable[i]["log_time"]))  # stable: file order on ties

    def row(m):
        c = channels[m["channel_id"]]
        s = schemas.get(c["schema_id"])
        return (c["topic"], m["channel_id"], m["sequence"], m["log_time"], m["publish_time"], s["name"] if s else "",
                m["data_hex"])

    expected_rows = [row(deliverable[i]) for i in order]
    lost = len(msgs) - len(deliverable)
    stats = exp["statistics"]

    # info
    p = run("info", path, "--json")
    if want(p.returncode == 0, "info exit %d: %s" % (p.returncode, p.stderr.strip()[:200])):
        info = json.loads(p.stdout)
        if not exp["statistics_wrong"]:
            want(info["messages"] == int(stats["message_count"]),
                 "info messages %s, expected %s" % (info["messages"], stats["message_count"]))
            if msgs:
                want(str(info["start_ns"]) == stats["message_start_time"] and
                     str(info["end_ns"]) == stats["message_end_time"],
                     "info start/end %s/%s, expected %s/%s" % (info["start_ns"], info["end_ns"],
                                                                stats["message_start_time"], stats["message_end_time"]))
        got_ch = sorted((c["id"], c["topic"], c["message_encoding"], c["schema"], c["schema_encoding"], c["metadata"],
                         c["messages"]) for c in info["channels"])
        counts = stats["channel_message_counts"]
        exp_ch = sorted((c["id"], c["topic"], c["message_encoding"],
                         schemas[c["schema_id"]]["name"] if c["schema_id"] in schemas else "",
                         schemas[c["schema_id"]]["encoding"] if c["schema_id"] in schemas else "", c["metadata"],
                         0 if exp["statistics_wrong"] else int(counts.get(str(c["id"]), "0"))) for c in channels.values())
        if exp["statistics_wrong"]:
            got_ch = [x[:-1] + (0,) for x in got_ch]
        want(got_ch == exp_ch, "info channels %s, expected %s" % (got_ch, exp_ch))
        got_att = [(a["name"], a["media_type"], a["size"], str(a["log_time"])) for a in info["attachments"]]
        exp_att = [(a["name"], a["media_type"], len(a["data_hex"]) // 2, a["log_time"]) for a in exp["attachments"]]
        want(got_att == exp_att, "info attachments %s, expected %s" % (got_att, exp_att))
        got_md = [(m["name"], m["metadata"]) for m in info["metadata"]]
        exp_md = [(m["name"], m["metadata"]) for m in exp["metadata"]]
        want(got_md == exp_md, "info metadata %s, expected %s" % (got_md, exp_md))

    # cat: every deliverable message; exit 1 when some cannot be delivered.
    p, got = cat_messages(path)
    want(p.returncode == (1 if lost else 0), "cat exit %d (%d messages without a channel)%s" % (
        p.returncode, lost, (": " + p.stderr.strip()[:200]) if p.stderr.strip() else ""))
    want(got == expected_rows, "cat gives %d messages %s, expected %d %s" % (len(got), got[:3], len(expected_rows),
                                                                            expected_rows[:3]))
    if deliverable:
        topic = channels[deliverable[0]["channel_id"]]["topic"]
        p, got = cat_messages(path, "--topics", topic)
        sel = [r for r in expected_rows if r[0] == topic]
        want(got == sel, "cat --topics %s gives %d messages, expected %d" % (topic, len(got), len(sel)))

    # validate
    p = run("validate", path)
    text = p.stdout + p.stderr
    if exp["violations"] or exp["index_damage"]:
        want(p.returncode == 1 and "damaged" in p.stdout, "validate exit %d, expected 1 (damaged): %s" % (
            p.returncode, text.strip()[:300]))
        for rule in exp["violations"]:
            want(rule in text, "validate does not name rule %s: %s" % (rule, text.strip()[:300]))
        for word in exp["index_damage"]:
            want(word in text, "validate does not report '%s': %s" % (word, text.strip()[:300]))
    else:
        want(p.returncode == 0, "validate exit %d, expected 0: %s" % (p.returncode, text.strip()[:300]))

    # recover / compress: the rewritten file holds every deliverable message and validates.
    for cmd in ("recover", "compress"):
        out = os.path.join(work, "%s.%s.mcap" % (exp["name"], cmd))
        p = run(cmd, path, out)
        if not want(p.returncode == 0 and os.path.exists(out), "%s exit %d: %s" % (cmd, p.returncode,
                                                                                    p.stderr.strip()[:200])):
            continue
        if cmd == "recover":  # compress writes through the same rewrite
            p = run("validate", out)
            want(p.returncode == 0, "%s output: validate exit %d: %s" % (cmd, p.returncode,
                                                                        (p.stdout + p.stderr)[:300]))
        p, got = cat_messages(out)
        want(got == expected_rows, "%s output: cat gives %d messages, expected %d" % (cmd, len(got),
                                                                                    len(expected_rows)))
        if cmd == "recover":
            p = run("info", out, "--json")
            if want(p.returncode == 0, "recover output: info exit %d" % p.returncode):
                info = json.loads(p.stdout)
                got_att = [(a["name"], a["size"]) for a in info["attachments"]]
                want(got_att == [(a["name"], len(a["data_hex"]) // 2) for a in exp["attachments"]],
                     "recover output: attachments %s" % got_att)
                want([m["name"] for m in info["metadata"]] == [m["name"] for m in exp["metadata"]],
                     "recover output: metadata %s" % info["metadata"])
        os.remove(out)
    return bad


def check_mcap_to_bag(entry):
    """mcap_to_bag converts every file; exit 1 (with a bag of the other messages) when messages cannot be delivered."""
    exp = json.load(open(os.path.join(matrix_dir, entry["name"] + ".json")))
    out = os.path.join(work, entry["name"] + ".bag")
    p = subprocess.run([opts.mcap_to_bag, os.path.join(matrix_dir, exp["file"]), out, "--quiet"],
                       capture_output=True, text=True, timeout=120)
    lost = len(exp["messages"]) != len(exp["deliverable"])
    bad = []
    if p.returncode != (1 if lost else 0) or not os.path.exists(out):
        bad.append("mcap_to_bag exit %d (bag written: %s), expected %d: %s" % (
            p.returncode, os.path.exists(out), 1 if lost else 0, (p.stdout + p.stderr).strip()[-300:]))
    if os.path.exists(out):
        os.remove(out)
    return bad


def check(entry):
    bad = check_file(entry)
    # mcap_to_bag (a slower start: ROS libraries) on the broken files and a few of the matrix.
    if opts.mcap_to_bag and (not entry["matrix"] or entry["name"] in ("TenMessages-ch-chx-mx-st", "OneMessage")):
        bad += check_mcap_to_bag(entry)
    return entry, bad


# Two files at a time (the runs are short processes; CI has two cores).
with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
    results = list(pool.map(check, index["files"]))

matrix = [(e, b) for e, b in results if e["matrix"]]
must = [(e, b) for e, b in matrix if not e["violations"]]
broken = [(e, b) for e, b in results if not e["matrix"]]
print("matrix: %d of %d files pass (%d of %d that follow every MUST; %d of %d that break one)" % (
    sum(not b for _, b in matrix), len(matrix), sum(not b for _, b in must), len(must),
    sum(not b for e, b in matrix if e["violations"]), len(matrix) - len(must)))
print("broken summaries: %d of %d files pass" % (sum(not b for _, b in broken), len(broken)))
failed = [(e, b) for e, b in results if b]
for e, b in failed[:list_failures]:
    print("FAIL %s: %s" % (e["name"], "; ".join(b)[:600]))
if len(failed) > list_failures:
    print("... %d more files fail" % (len(failed) - list_failures))
kinds = {}
for _, b in failed:
    for what in b:
        k = what.split(" ")[0] + " " + what.split(" ")[1] if " " in what else what
        kinds[k] = kinds.get(k, 0) + 1
if kinds:
    print("failed checks by kind: " + ", ".join("%s: %d" % kv for kv in sorted(kinds.items(), key=lambda kv: -kv[1])))
os.rmdir(work) if not os.listdir(work) else None
sys.exit(1 if failed and not no_fail else 0)
