#!/usr/bin/env python3
"""Every C++ tool's command line follows README "Conventions": --help prints
the usage on stdout and exits 0; a usage error (an unknown option, a missing or malformed value, a missing or extra
argument, an unknown command) exits 64 with "TOOL: why" and "(TOOL --help)" on stderr, before any work (nothing on
stdout, no file written). Tools with commands (uni_mcap, uni_mcap_bench): the same for the tool and for each command.

usage: check_tool_cli.py BIN_DIR"""
import os
import subprocess
import sys
import tempfile

bin_dir = sys.argv[1]
failures = []

# Tools on cli::Args, with usage errors of their own beyond the unknown option (arguments after the tool name).
TOOLS = {
    "uni_mcap": [[], ["frobnicate"], ["--json", "info", "f.mcap"]],
    "uni_mcap_bench": [[], ["frobnicate"]],
    "mcap_to_bag": [["in.mcap"], ["in.mcap", "out.bag", "extra"], ["in.mcap", "out.bag", "--topics"],
                    ["in.mcap", "out.bag", "--chunk-size", "big"], ["in.mcap", "out.bag", "--compression", "zip"],
                    ["in.mcap", "out", "--trajectory", "t.tum", "--start", "1"],
                    ["in.mcap", "out.bag", "--max-gap", "1"], ["in.mcap", "out.bag", "--quiet=yes"]],
    "uni_anonymize": [["in.mcap"], ["in.mcap", "out.mcap", "--margin", "wide"], ["in.mcap", "out.mcap", "--hold", "2.5"],
                      ["in.mcap", "out.mcap", "--quality", "0"], ["in.mcap", "out.mcap", "--blur", "gauss"],
                      ["in.mcap", "out.mcap", "--no-faces", "--no-plates"], ["in.mcap", "out.mcap", "--report"]],
    "uni_audit": [[], ["a.mcap", "b.mcap"], ["a.mcap", "--min-height", "x"], ["a.mcap", "--min-impulses", "2.5"],
                  ["a.mcap", "--height-source", "sonar"], ["a.mcap", "--out"]],
    "uni_sim_view": [[], ["--base", "1,2", "--out", "x.png"], ["--base", "1,2,3"],
                     ["--base", "1,2,3", "--out", "x.png", "--bench", "3"], ["--base", "1,2,3", "--bench", "0"],
                     ["--base", "1,2,3", "--out", "x.png", "--mount", "scooter"],
                     ["--base", "1,2,3", "--out", "x.png", "--render-scale", "2"], ["--base", "1,2,3", "--seed", "x"]],
    "uni_synth": [], "uni_phone_sim": [], "uni_predict": [], "uni_topomap": [], "uni_policy_bench": [],
    "uni_recover": [[], ["r.mcap", "--set", "x"], ["r.mcap", "--param", "x"], ["r.mcap", "--tum-intrinsics", "1,2"],
                    ["r.mcap", "--out", "p"], ["a.mcap", "b.mcap"]],
    "uni_eval_policy": [[], ["--model", "m.pt", "--out", "o"], ["--data", "d", "--model", "m.pt", "--out", "o", "--bootstrap", "x"]],
    "uni_eval_traj": [[], ["e.tum"], ["e.tum", "--gt", "g.tum", "--window-s", "x"]],
    "uni_da3_synth": [["r.mcap"], ["r.mcap", "--out", "o", "--seed", "-1"], ["r.mcap", "--out", "o", "--scale-range", "1"],
                      ["r.mcap", "--out", "o", "--corrupt-window", "x"]],
}
# The commands of the tools with commands, with usage errors of each (after the command's name).
COMMANDS = {
    "uni_mcap": {"info": [[], ["f.mcap", "--raw"]], "cat": [["f.mcap", "--limit", "x"], ["f.mcap", "--start", "soon"]],
                 "validate": [["a.mcap", "b.mcap"]], "recover": [["in.mcap"], ["a.mcap", "a.mcap"]],
                 "compress": [["in.mcap", "out.mcap", "--compression", "brotli"],
                              ["in.mcap", "out.mcap", "--chunk-size", "0"], ["in.mcap", "out.mcap", "--level", "x"]]},
    "uni_mcap_bench": {"generate": [[], ["f.mcap", "--mb", "0"], ["f.mcap", "--compression", "brotli"]],
                       "read": [[], ["f.mcap", "--repeat", "x"], ["f.mcap", "--mb", "5"]],
                       "partial": [["in.mcap"], ["in.mcap", "out.mcap", "--drop", "Bogus"]]},
}


def run(tool, args, cwd):
    p = subprocess.run([os.path.join(bin_dir, tool)] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                       text=True, timeout=120, cwd=cwd, stdin=subprocess.DEVNULL)
    return p.returncode, p.stdout, p.stderr


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL: " + what)


def expect_help(name, tool, args, cwd):
    rc, out, err = run(tool, args, cwd)
    check(rc == 0 and "usage" in out and err == "",
          "%s %s: exit %d (want 0), usage on stdout: %s, stderr: %r" % (tool, " ".join(args), rc, "usage" in out,
                                                                         err[-300:]))


def expect_usage(name, tool, args, cwd):
    rc, out, err = run(tool, args, cwd)
    check(rc == 64 and err.startswith(name + ": ") and "(%s --help)" % name in err and out == "",
          "%s %s: exit %d (want 64), stderr %r, stdout %r" % (tool, " ".join(args), rc, err[-300:], out[-200:]))


with tempfile.TemporaryDirectory() as cwd:  # nothing may appear here
    cases = 0
    for tool, errors in TOOLS.items():
        for h in ("--help", "-h"):
            expect_help(tool, tool, [h], cwd)
        for args in [["--no-such-option"]] + errors:
            expect_usage(tool, tool, args, cwd)
        cases += 3 + len(errors)
        for cmd, cmd_errors in COMMANDS.get(tool, {}).items():
            name = tool + " " + cmd
            expect_help(name, tool, [cmd, "--help"], cwd)
            for args in [["--no-such-option"]] + cmd_errors:
                expect_usage(name, tool, [cmd] + args, cwd)
            cases += 2 + len(cmd_errors)
        if tool in COMMANDS:
            expect_help(tool, tool, ["help"], cwd)
            cases += 1
    check(os.listdir(cwd) == [], "usage errors wrote files: %s" % os.listdir(cwd))

if failures:
    print("%d of %d check(s) failed" % (len(failures), cases))
    sys.exit(1)
print("tool_cli: %d tools, %d cases: --help exits 0, usage errors exit 64" % (len(TOOLS), cases))
