#!/usr/bin/env python3
"""uni_anonymize end to end (the tool; the library's checks on a real photograph are in test/unit/privacy_test.cpp):

1. a short uni_synth recording through the cascade path: exit 0, the report (JSON), the contact sheet (PNG); read back
   by an independent MCAP library (@mcap/core, test/mcap/js/read_mcap.mjs): schemas, channels, every non-RGB message
   (bytes, times, sequence), attachments and metadata unchanged, a "uni_anonymize" metadata record added, the RGB
   messages that the report calls unchanged byte-identical;
2. the EgoBlur path with TorchScript modules of the released models' signature (test/privacy/
   make_egoblur_test_models.py): center_box.pt as the face model blurs the centre of every frame: the centre loses
   its high-frequency energy, the rest barely changes, the JPEGs keep the source's size and quantisation tables;
3. usage and bad input: exit codes 64 and 2, nothing left under the output name.
Usage: check_uni_anonymize.py UNI_ANONYMIZE UNI_SYNTH MCAP_JS_DIR EGOBLUR_TEST_MODELS WORKDIR"""
import io
import json
import os
import shutil
import subprocess
import sys

import numpy as np
from PIL import Image

tool, synth, js, models, work = (os.path.abspath(a) for a in sys.argv[1:6])
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL: " + what, flush=True)
    return cond


def run(args, timeout=300):
    p = subprocess.run(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout, text=True)
    return p.returncode, p.stdout, p.stderr


def read_mcap(path):
    p = subprocess.run(["node", os.path.join(js, "read_mcap.mjs"), path], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, timeout=300, cwd=js)
    if p.returncode != 0:
        raise RuntimeError("@mcap/core cannot read %s: %s" % (path, p.stderr.decode()))
    return json.loads(p.stdout)


def varint(data, pos):
    v, shift = 0, 0
    while True:
        b = data[pos]
        pos += 1
        v |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return v, pos


def protobuf_fields(data):
    """Top-level fields of a protobuf message: {number: [bytes or int]}."""
    out, pos = {}, 0
    while pos < len(data):
        key, pos = varint(data, pos)
        num, wire = key >> 3, key & 7
        if wire == 0:
            v, pos = varint(data, pos)
            out.setdefault(num, []).append(v)
        elif wire == 2:
            n, pos = varint(data, pos)
            out.setdefault(num, []).append(bytes(data[pos:pos + n]))
            pos += n
        elif wire == 1:
            pos += 8
        elif wire == 5:
            pos += 4
        else:
            raise ValueError("wire type %d" % wire)
    return out


def jpeg_of(message_hex):
    # foxglove.CompressedImage: timestamp 1, data 2, format 3, frame_id 4
    return protobuf_fields(bytes.fromhex(message_hex))[2][0]


def hf_energy(grey):
    g = grey.astype(np.float64)
    lap = -4 * g[1:-1, 1:-1] + g[:-2, 1:-1] + g[2:, 1:-1] + g[1:-1, :-2] + g[1:-1, 2:]
    return float(lap.var())


def compare(a, b, rgb_topic="/camera/rgb/compressed"):
    """Everything but RGB identical; returns (pairs of RGB message hex, count identical)."""
    check(a["schemas"] == b["schemas"], "schemas unchanged")
    check(a["channels"] == b["channels"], "channels unchanged")
    check(a["attachments"] == b["attachments"], "attachments unchanged")
    names = [m["name"] for m in b["metadata"]]
    check(b["metadata"][:len(a["metadata"])] == a["metadata"], "the input's metadata records unchanged, in order")
    check(names[len(a["metadata"]):] == ["uni_anonymize"], "one metadata record added: %s" % names)
    check(len(a["messages"]) == len(b["messages"]), "message count %d vs %d" % (len(a["messages"]), len(b["messages"])))
    pairs, same = [], 0
    for x, y in zip(a["messages"], b["messages"]):
        for k in ("channel_id", "topic", "sequence", "log_time", "publish_time"):
            if x[k] != y[k]:
                check(False, "message %s/%s: %s differs" % (x["topic"], x["log_time"], k))
                break
        if x["topic"] == rgb_topic:
            pairs.append((x["data_hex"], y["data_hex"]))
            same += x["data_hex"] == y["data_hex"]
        elif x["data_hex"] != y["data_hex"]:
            check(False, "message %s at %s changed" % (x["topic"], x["log_time"]))
    return pairs, same, b["metadata"][-1]


def main():
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    rec = os.path.join(work, "rec.mcap")
    rc, _, err = run([synth, "--out", rec, "--duration", "1.5", "--width", "640", "--height", "360", "--quiet",
                      "--no-tum"])
    if not check(rc == 0, "uni_synth: " + err):
        return
    a = read_mcap(rec)

    # 1. Cascades (the default detectors).
    out = os.path.join(work, "cascade.mcap")
    preview = os.path.join(work, "preview")
    os.makedirs(preview)
    report = os.path.join(work, "cascade.json")
    rc, _, err = run([tool, rec, out, "--preview", preview, "--report", report])
    check(rc == 0, "cascade run exit %d: %s" % (rc, err))
    r = json.load(open(report))
    check(r["rgb_frames"] == 45, "45 RGB frames: %s" % r["rgb_frames"])
    check(r["frames_unchanged"] + r["frames_reencoded"] == 45, "every frame unchanged or re-encoded")
    check(r["source_quality_estimate"] == 85, "source quality estimated as uni_synth's 85: %s" %
          r["source_quality_estimate"])
    check({d["detector"] for d in r["detectors"]} == {"opencv_cascade"}, "cascade detectors: %s" % r["detectors"])
    check(set(r["classes"]) == {"face", "license_plate"}, "counts per class")
    sheet = os.path.join(preview, "cascade.contact_sheet.png")
    check(os.path.isfile(sheet) and open(sheet, "rb").read(8) == b"\x89PNG\r\n\x1a\n", "contact sheet PNG " + sheet)
    check(not os.path.exists(out + ".partial"), "no .partial left")
    b = read_mcap(out)
    pairs, same, md = compare(a, b)
    check(same == r["frames_unchanged"], "RGB byte-identical where unchanged: %d vs %d" % (same, r["frames_unchanged"]))
    check("opencv_cascade" in md["metadata"]["detectors"], "metadata names the detectors")
    check(md["metadata"]["rgb_frames"] == "45", "metadata counts")

    # 2. EgoBlur with the test modules: a box in the centre of every frame (faces), blue patches (plates: none here).
    out = os.path.join(work, "egoblur.mcap")
    report = os.path.join(work, "egoblur.json")
    rc, _, err = run([tool, rec, out, "--face-model", os.path.join(models, "center_box.pt"), "--lp-model",
                      os.path.join(models, "blue_patch.pt"), "--margin", "0", "--margin-px", "0", "--blur", "box",
                      "--report", report, "--quiet"])
    check(rc == 0, "EgoBlur run exit %d: %s" % (rc, err))
    r = json.load(open(report))
    check(r["frames_reencoded"] == 45, "every frame re-encoded: %s" % r["frames_reencoded"])
    check(r["classes"]["face"]["frames_with_detection"] == 45, "a face in every frame")
    check(r["classes"]["license_plate"]["frames_with_detection"] == 0, "no blue patch, no plate")
    check(all(d["detector"] == "egoblur" and d["score_threshold"] == 0.9 for d in r["detectors"]),
          "EgoBlur detectors with their thresholds: %s" % r["detectors"])
    b = read_mcap(out)
    pairs, same, md = compare(a, b)
    check(same == 0, "no RGB frame unchanged")
    for i in (0, 22, 44):
        ja, jb = jpeg_of(pairs[i][0]), jpeg_of(pairs[i][1])
        ia, ib = Image.open(io.BytesIO(ja)), Image.open(io.BytesIO(jb))
        check(ia.size == ib.size == (640, 360), "frame %d: size kept %s %s" % (i, ia.size, ib.size))
        check(ia.quantization == ib.quantization, "frame %d: the source's quantisation tables" % i)
        ga = np.asarray(ia.convert("L")).astype(np.int32)
        gb = np.asarray(ib.convert("L")).astype(np.int32)
        centre = (slice(90 + 8, 270 - 8), slice(160 + 8, 480 - 8))
        e_a, e_b = hf_energy(ga[centre]), hf_energy(gb[centre])
        check(e_b < 0.1 * e_a, "frame %d: centre blurred (high-frequency energy %.1f -> %.1f)" % (i, e_a, e_b))
        mask = np.ones(ga.shape, bool)
        mask[90 - 16:270 + 16, 160 - 16:480 + 16] = False
        diff = np.abs(ga - gb)[mask]
        check(diff.mean() < 1.0, "frame %d: outside the box barely changes (mean |diff| %.2f)" % (i, diff.mean()))

    # 3. Usage and bad input.
    bad_out = os.path.join(work, "bad.mcap")
    junk = os.path.join(work, "junk.mcap")
    open(junk, "w").write("not an mcap file")
    for args, want, what in (
            ([], 64, "no arguments"),
            ([rec], 64, "one argument"),
            ([rec, bad_out, "--bogus"], 64, "unknown option"),
            ([rec, bad_out, "--quality", "0"], 64, "--quality 0"),
            ([rec, bad_out, "--detect-every", "3", "--hold", "1"], 64, "detect-every 3 with hold 1"),
            ([rec, bad_out, "--no-faces", "--no-plates"], 64, "nothing to detect"),
            ([os.path.join(work, "missing.mcap"), bad_out], 2, "missing input"),
            ([junk, bad_out], 2, "not MCAP"),
            ([rec, bad_out, "--face-model", os.path.join(work, "missing.pt")], 2, "missing model"),
            ([rec, bad_out, "--face-model", junk], 2, "not a TorchScript model"),
            ([rec, bad_out, "--face-cascade", junk], 2, "not a cascade")):
        rc, _, err = run([tool] + args)
        check(rc == want, "%s: exit %d (want %d): %s" % (what, rc, want, err.strip()[:200]))
        check(not os.path.exists(bad_out) and not os.path.exists(bad_out + ".partial"),
              "%s: nothing written under the output name" % what)
    rc, text, _ = run([tool, "--help"])
    check(rc == 0 and "--face-model" in text and "--detect-every" in text and "Exit status" in text, "--help")


if __name__ == "__main__":
    main()
    if failures:
        print("%d check(s) failed" % len(failures))
        sys.exit(1)
    shutil.rmtree(work, ignore_errors=True)
    print("uni_anonymize: all checks passed")
