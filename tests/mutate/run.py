#!/usr/bin/env python3
"""make mutate: plants one known bug at a time and checks that its test fails.

Each tests/mutate/NAME.plant names the invariant it breaks (comment lines),
the test that owns it ("test:"), and one or more edits: a "file:" and then
"find:"/"replace:" pairs (\\n in a value is a newline, \\\\ a backslash). Every find must occur
exactly once in its file, so a plant whose code has moved is reported as
stale instead of silently planting nothing.

For each plant: a scratch copy of the tree (the files git tracks or would
track, plus the normal build, mtimes kept, so make rebuilds only what the
plant touches) in build/mutate/NAME, the plant applied, the normal build
made, the owning test run by tests/run-tests.sh. A test that fails has
caught its plant (its log is kept as build/mutate/NAME.log); one that
passes missed it. Prints one line per plant and
"N caught, M missed"; exits 1 unless every plant was caught.

    python3 tests/mutate/run.py [NAME ...]
"""
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PLANTS = os.path.join(ROOT, "tests", "mutate")
SCRATCH = os.path.join(ROOT, "build", "mutate")


def parse(path):
    plant = {"test": None, "edits": []}
    current = None
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.rstrip("\n")
            if not line.strip() or line.startswith("#"):
                continue
            key, sep, value = line.partition(": ")
            if not sep:
                sys.exit(f"{path}:{n}: expected 'KEY: VALUE', got {line!r}")
            # \n is a newline, \\ a backslash (a C string's "\\n" is \\\\n).
            value = value.replace("\\\\", "\0").replace("\\n", "\n").replace("\0", "\\")
            if key == "test":
                plant["test"] = value
            elif key == "file":
                current = value
            elif key == "find":
                if current is None:
                    sys.exit(f"{path}:{n}: 'find:' before any 'file:'")
                plant["edits"].append([current, value, None])
            elif key == "replace":
                if not plant["edits"] or plant["edits"][-1][2] is not None:
                    sys.exit(f"{path}:{n}: 'replace:' without its 'find:'")
                plant["edits"][-1][2] = value
            else:
                sys.exit(f"{path}:{n}: unknown key {key!r}")
    if not plant["test"] or not plant["edits"] or plant["edits"][-1][2] is None:
        sys.exit(f"{path}: a plant needs a test: and find:/replace: pairs")
    return plant


def copy_tree(dest):
    shutil.rmtree(dest, ignore_errors=True)
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = os.path.join(ROOT, rel)
        if not os.path.isfile(src):
            continue
        os.makedirs(os.path.dirname(os.path.join(dest, rel)), exist_ok=True)
        shutil.copy2(src, os.path.join(dest, rel))
    for part in ("build/opt", "build/gen"):
        if os.path.isdir(os.path.join(ROOT, part)):
            shutil.copytree(os.path.join(ROOT, part), os.path.join(dest, part), symlinks=True,
                            ignore=shutil.ignore_patterns("test-tmp"))


def apply(dest, plant):
    for rel, find, replace in plant["edits"]:
        path = os.path.join(dest, rel)
        text = open(path).read()
        if text.count(find) != 1:
            return f"stale: {rel} holds {text.count(find)} copies of {find!r}, not 1"
        open(path, "w").write(text.replace(find, replace))
    return None


def why(log, output):
    """The test's own words for its failure: its log's first failure line."""
    lines = open(log, errors="replace").read().splitlines() if os.path.exists(log) else []
    lines += [l.strip() for l in output.splitlines() if l.startswith("    ")]
    for line in lines:
        if line.startswith(("FAIL", "[  FAILED", "[  ERROR")) or "FAIL:" in line:
            return line.strip()[:200]
    return (lines[-1].strip() if lines else "(no log)")[:200]


def main(names):
    paths = sorted(p for p in os.listdir(PLANTS) if p.endswith(".plant"))
    if names:
        missing = [n for n in names if n + ".plant" not in paths]
        if missing:
            sys.exit(f"mutate: no such plant: {', '.join(missing)}")
        paths = [n + ".plant" for n in names]
    env = dict(os.environ, POCL_CACHE_DIR=os.path.join(ROOT, "build", "pocl-cache"))
    caught, missed = [], []
    for p in paths:
        name = p[: -len(".plant")]
        plant = parse(os.path.join(PLANTS, p))
        dest = os.path.join(SCRATCH, name)
        copy_tree(dest)
        problem = apply(dest, plant)
        start = time.time()
        if not problem:
            build = subprocess.run(["make", "-s", "-j2", "build-normal"], cwd=dest, env=env,
                                   capture_output=True, text=True)
            if build.returncode:
                problem = "the plant does not build:\n" + build.stdout[-2000:] + build.stderr[-2000:]
        if problem:
            missed.append(name)
            print(f"BROKEN {name}: {problem}", flush=True)
            continue
        test = subprocess.run(["sh", "tests/run-tests.sh", "build/opt", plant["test"]], cwd=dest,
                              env=env, capture_output=True, text=True)
        took = time.time() - start
        if test.returncode:
            caught.append(name)
            kept = os.path.join(SCRATCH, name + ".log")
            logs = os.path.join(dest, "build", "opt", "test-tmp")
            for log in os.listdir(logs) if os.path.isdir(logs) else []:
                if log.endswith(".log"):
                    shutil.copy(os.path.join(logs, log), kept)
            print(f"caught {name}: {plant['test']} failed ({took:.0f} s): {why(kept, test.stdout)}",
                  flush=True)
            shutil.rmtree(dest, ignore_errors=True)
        else:
            missed.append(name)
            print(f"MISSED {name}: {plant['test']} passed with the plant in ({took:.0f} s); "
                  f"scratch copy kept in {os.path.relpath(dest, ROOT)}", flush=True)
    print(f"mutate: {len(caught)} caught, {len(missed)} missed")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
