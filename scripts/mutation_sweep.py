#!/usr/bin/python3
"""Mutation sweep: does some test fail when the code is wrong?

Each mutation in MUTATIONS (default scripts/mutations.json) replaces one exact string (it must
occur exactly once) in one source file, rebuilds one target in BUILD (default build/), runs its
tests, and puts the file back, also on error or Ctrl-C. The tests: the target's gtest binary
(optionally with a gtest "filter"), or, for an entry with "ctest": REGEX, the ctest tests that
match it (the CLI's script tests; "target" is then what they run, e.g. cotreg; every target an
earlier mutation was built into is rebuilt too, with this mutation, as the regex may run it).
A mutation is "killed" when the build or a test fails, "SURVIVED" when every test passes: then
no test checks that behaviour. Prints one line per mutation and exits 1 if any survived. First
each (binary, filter) is run on the unmutated sources: if one fails, it stops with exit 2.

    scripts/mutation_sweep.py [--build build] [--only SUBSTRING] [MUTATIONS.json]

Run it on a clean tree of a configured build (it edits sources in place); it rebuilds the
touched targets with the original sources at the end. docs/testing.md has the last run.
"""
import argparse, json, os, subprocess, sys, time

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
ap.add_argument("mutations", nargs="?", default=os.path.join(root, "scripts", "mutations.json"))
ap.add_argument("--build", default=os.path.join(root, "build"))
ap.add_argument("--only", default="", help="run the mutations whose name contains this")
ap.add_argument("--jobs", default="2")
a = ap.parse_args()
muts = [m for m in json.load(open(a.mutations)) if a.only in m["name"]]


def run_tests(m):
    if m.get("ctest"):
        r = subprocess.run(["ctest", "--test-dir", a.build, "-R", m["ctest"], "--output-on-failure"], capture_output=True,
                           text=True, errors="replace", timeout=1800)
        if "No tests were found" in r.stdout + r.stderr:  # a regex that matches nothing checks nothing
            r.returncode = r.returncode or 3
        return r
    cmd = [os.path.join(a.build, m["target"]), "--gtest_brief=1"]
    if m.get("filter"):
        cmd.append("--gtest_filter=" + m["filter"])
    r = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=1800)
    if "[==========] 0 tests from" in r.stdout:  # a filter that matches no test of the target checks nothing
        r.returncode = r.returncode or 3
    return r


def failed_tests(r):
    """The names of the failed tests in a gtest binary's or ctest's output."""
    names = [l.split("]", 1)[1].split()[0].rstrip(",") for l in r.stdout.splitlines() if l.startswith("[  FAILED  ]")]
    names = [n for n in names if not n.isdigit()]  # "[  FAILED  ] 1 test, listed below:" (ctest prints the whole gtest output)
    names += [l.split(" - ", 1)[1].split()[0] for l in r.stdout.splitlines()
              if " - " in l and l.strip().split(" ", 1)[0].isdigit() and l.rstrip().endswith(")")]
    return list(dict.fromkeys(names))


# Baseline: each (binary, filter) must pass on the unmutated sources, else a failing test would
# "kill" every mutation aimed at it.
for t, f, c in dict.fromkeys((m["target"], m.get("filter", ""), m.get("ctest", "")) for m in muts):
    b = subprocess.run(["make", "-C", a.build, t, "-j" + a.jobs], capture_output=True, text=True, errors="replace")
    if b.returncode != 0 or run_tests({"target": t, "filter": f, "ctest": c}).returncode != 0:
        what = f"ctest -R {c}" if c else f"{t} --gtest_filter={f or '*'}"
        print(f"BASELINE FAILS: {what} on the unmutated sources, or runs no test (fix that first)", flush=True)
        sys.exit(2)
survived, targets = [], set()
for m in muts:
    path = os.path.join(root, m["file"])
    src = open(path).read()
    n = src.count(m["old"])
    if n != 1:
        print(f"{m['name']}: STALE ({n} matches of its text in {m['file']}; update scripts/mutations.json)", flush=True)
        survived.append(m["name"])
        continue
    targets.add(m["target"])
    t0 = time.time()
    try:
        with open(path, "w") as f:
            f.write(src.replace(m["old"], m["new"]))
        # A ctest regex may also run gtest binaries an earlier mutation was built into (their source
        # is back, the binary is not until rebuilt): rebuild every target built so far, with this
        # mutation, so that no stale binary fails in its place.
        build = sorted(targets) if m.get("ctest") else [m["target"]]
        b = subprocess.run(["make", "-C", a.build, *build, "-j" + a.jobs], capture_output=True, text=True,
                           errors="replace")
        if b.returncode != 0:
            verdict = "killed (build fails)"
        else:
            r = run_tests(m)
            failed = failed_tests(r)
            if r.returncode != 0:
                names = ", ".join(failed[:3]) + (f" and {len(failed) - 3} more" if len(failed) > 3 else "")
                verdict = "killed by " + (names if failed else f"exit {r.returncode}")
            else:
                verdict = "SURVIVED"
                survived.append(m["name"])
    finally:
        with open(path, "w") as f:
            f.write(src)
    print(f"{m['name']}: {verdict} ({time.time() - t0:.0f} s)", flush=True)
for t in sorted(targets):  # leave the build matching the sources
    subprocess.run(["make", "-C", a.build, t, "-j" + a.jobs], capture_output=True)
print(f"{len(muts) - len(survived)} of {len(muts)} killed" + (": survivors " + "; ".join(survived) if survived else ""))
sys.exit(1 if survived else 0)
