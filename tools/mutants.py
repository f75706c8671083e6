"""Mutation check: plant each curated bug of tools/mutants.toml and see the tests catch it.

Usage (from the repository root; `make mutants` does this):

    .venv/bin/python tools/mutants.py [--only NAME ...] [--no-baseline] [--list]

The repository's files (git ls-files: tracked and untracked-not-ignored) are copied into a
temporary directory; the worktree itself is never modified. The fast tests of the list are
first run there unmutated (the baseline must pass, else every verdict would be meaningless).
Then each mutation in turn: its ``old`` text is replaced by ``new`` in the copy (``old`` must
occur exactly once — the runner stops with exit code 2 before running anything if any entry
does not match the current code), the tests run with ``pytest -x`` (stop at the first
failure), the file is restored. A mutation with ``regenerate = true`` also rewrites the
golden files with the mutated code first (`make golden` after a bug), then restores them;
a mutation's own ``tests`` list replaces the common one (to show what a given test catches).
A table of caught/survived is printed; the exit code is 1 if any mutation survived (or its
run hit TIMEOUT, which is reported as such and proves nothing either way).
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIST = ROOT / "tools" / "mutants.toml"
TIMEOUT = 1200  # seconds per test run


def load(path=LIST):
    spec = tomllib.loads(path.read_text())
    mutations = spec["mutation"]
    names = [m["name"] for m in mutations]
    duplicate = {n for n in names if names.count(n) > 1}
    if duplicate:
        raise SystemExit(f"{path}: duplicate mutation names {sorted(duplicate)}")
    return spec["tests"], mutations


def check(mutations, root=ROOT):
    """Every ``old`` occurs exactly once in its file; else stop loudly (exit 2)."""
    bad = []
    for m in mutations:
        path = root / m["file"]
        if not path.is_file():
            bad.append(f"{m['name']}: no file {m['file']}")
            continue
        count = path.read_text().count(m["old"])
        if count != 1:
            bad.append(f"{m['name']}: old text found {count} times in {m['file']} "
                       f"(expected once): {m['old']!r}")
        if m["old"] == m["new"]:
            bad.append(f"{m['name']}: old and new are the same")
    if bad:
        print("tools/mutants.toml does not match the code:", *bad, sep="\n  ", file=sys.stderr)
        raise SystemExit(2)


def copy_repository(target):
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for name in filter(None, files):
        source = ROOT / name
        if source.is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / name)


def environment(copy):
    env = dict(os.environ, PYTHONPATH=str(copy), PYTHONDONTWRITEBYTECODE="1")
    where = subprocess.run([sys.executable, "-c", "import ujstab; print(ujstab.__file__)"],
                           cwd=copy, env=env, check=True, capture_output=True, text=True)
    if not Path(where.stdout.strip()).is_relative_to(copy):
        raise SystemExit(f"the copy's ujstab is not the one imported: {where.stdout.strip()}")
    return env


def run_tests(copy, env, tests, timeout=TIMEOUT):
    """(returncode, first failing test or '', seconds); returncode -1 if cut off."""
    start = time.perf_counter()
    try:
        out = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p",
                              "no:cacheprovider", "-m", "not slow", *tests], cwd=copy, env=env,
                             capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "timeout", time.perf_counter() - start
    failed = next((line.split()[1] for line in out.stdout.splitlines()
                   if line.startswith(("FAILED ", "ERROR "))), "")
    return out.returncode, failed, time.perf_counter() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="NAME", help="run these mutations only")
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    parser.add_argument("--list", action="store_true", help="check and list, run nothing")
    parser.add_argument("--timeout", type=float, default=TIMEOUT, metavar="SECONDS",
                        help=f"limit per test run (default {TIMEOUT}; a busy machine needs more)")
    args = parser.parse_args(argv)
    tests, mutations = load()
    check(mutations)
    if args.only:
        unknown = set(args.only) - {m["name"] for m in mutations}
        if unknown:
            raise SystemExit(f"unknown mutation(s): {', '.join(sorted(unknown))}")
        mutations = [m for m in mutations if m["name"] in args.only]
    if args.list:
        for m in mutations:
            print(f"{m['name']:28} {m['section']:18} {m['description']}")
        return 0

    results = []
    with tempfile.TemporaryDirectory(prefix="ujstab-mutants-") as tmp:
        copy = Path(tmp)
        copy_repository(copy)
        env = environment(copy)
        if not args.no_baseline:
            code, failed, seconds = run_tests(copy, env, tests, args.timeout)
            print(f"baseline: exit {code} in {seconds:.0f} s", file=sys.stderr)
            if code != 0:
                raise SystemExit(f"the unmutated tests fail ({failed}); fix that first")
        for m in mutations:
            path = copy / m["file"]
            original = path.read_text()
            path.write_text(original.replace(m["old"], m["new"], 1))
            data = copy / "tests" / "data"
            saved = {f: f.read_bytes() for f in data.iterdir()} if m.get("regenerate") else {}
            try:
                if m.get("regenerate"):  # a wrong engine followed by `make golden`
                    subprocess.run([sys.executable, "tests/make_golden.py"], cwd=copy, env=env,
                                   check=True, capture_output=True, timeout=TIMEOUT)
                code, failed, seconds = run_tests(copy, env, m.get("tests", tests), args.timeout)
            finally:
                path.write_text(original)
                for f, content in saved.items():
                    f.write_bytes(content)
            # A run cut off by TIMEOUT proves nothing: it is neither caught nor survived.
            verdict = "survived" if code == 0 else "timeout" if code == -1 else "caught"
            results.append((m, verdict, failed or f"exit {code}", seconds))
            print(f"{m['name']}: {verdict} ({seconds:.0f} s) {failed}", file=sys.stderr)

    width = max(len(m["name"]) for m, *_ in results)
    print(f"\n| {'mutation':{width}} | section | result | first failing test | s |")
    print(f"|{'-' * (width + 2)}|---|---|---|---|")
    for m, verdict, failed, seconds in results:
        print(f"| {m['name']:{width}} | {m['section']} | {verdict} | {failed} | {seconds:.0f} |")
    survived = [m["name"] for m, verdict, *_ in results if verdict == "survived"]
    timeout = [m["name"] for m, verdict, *_ in results if verdict == "timeout"]
    caught = len(results) - len(survived) - len(timeout)
    print(f"\n{caught} of {len(results)} caught"
          + (f"; SURVIVED: {', '.join(survived)}" if survived else "")
          + (f"; TIMED OUT (unknown): {', '.join(timeout)}" if timeout else ""))
    return 1 if survived or timeout else 0


if __name__ == "__main__":
    sys.exit(main())
