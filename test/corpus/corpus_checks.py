"""What the two uni_corpus tests share (check_uni_corpus.py, check_uni_corpus_slurm.py): the failure list, check(),
run() of a command with an expected exit status, a fresh work folder with the short uni_synth recordings, the end."""
import os
import shutil
import subprocess
import sys

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)
    return cond


def run(args, expect=0, timeout=600, **kw):
    p = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout, **kw)
    check(p.returncode == expect, "%s: exit %d (expected %d)\n%s\n%s" % (" ".join(map(str, args)), p.returncode,
                                                                          expect, p.stdout[-3000:], p.stderr[-3000:]))
    return p


def fresh_work_with_recordings(work, synth, seeds=(1, 2, 3)):
    """Empties WORK, enters it and writes rec/r<seed>.mcap (+ .tum ground truth): 6 s, 320x180, 10 fps."""
    if os.path.isdir(work):
        shutil.rmtree(work)
    os.makedirs(work)
    os.chdir(work)
    os.makedirs("rec")
    for seed in seeds:
        run([synth, "--out", "rec/r%d.mcap" % seed, "--seed", seed, "--duration", 6, "--width", 320, "--height", 180,
             "--fps", 10, "--quiet"])


def finish():
    if failures:
        print("%d check(s) failed" % len(failures))
        sys.exit(1)
    print("all checks passed")
