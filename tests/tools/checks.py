"""What the tools tests share: their arguments, a check that prints its verdict and remembers
failures, and the exit that reports them (1 when any check failed)."""
import argparse
import os
import shutil
import sys

failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)


def finish(suite):
    if failures:
        print(f"{len(failures)} check(s) failed", file=sys.stderr)
        sys.exit(1)
    print(f"all {suite} checks passed")


def arguments():
    """--biosph EXE --root SOURCE --work SCRATCH; the scratch directory starts empty."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--biosph", required=True)
    ap.add_argument("--root", required=True)
    ap.add_argument("--work", required=True)
    a = ap.parse_args()
    shutil.rmtree(a.work, ignore_errors=True)
    os.makedirs(a.work)
    return a
