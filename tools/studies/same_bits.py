#!/usr/bin/python3
"""Runs every shipped case (tools/cases/*.toml) for a fixed number of steps with two biosph
builds and compares their checkpoints dataset by dataset, bit for bit.

A refactoring that must not change the numerics (docs/adding-a-module.md) is checked with it:

    /usr/bin/python3 tools/studies/same_bits.py --old OLD/biosph --new build/tools/biosph

A dataset that only one checkpoint holds must be all zeros there, or one of the fields that start
as a copy or the identity (START_VALUED): a build that no longer keeps a field the case does not
use (a fluid run's stress, the reference position of a solid the case does not have) writes no
array for it. The clocks and
counters of the checkpoint's attributes must be equal too. The monitor CSV's columns, matched
by name, must agree within 1e-12 of each column's largest value: a sum that cancels (the flux of
a fluid at rest) may differ in its last bits where the compiler fuses its multiply-adds in one
build and not in the other. Exit code 1 on any difference.
"""
import argparse
import pathlib
import subprocess
import sys
import tempfile

import h5py
import numpy as np

# fields a buffer starts from others (physics/fields.hpp): X = x, F = I, v_w = v
START_VALUED = ("reference_position.", "deformation_gradient.", "mirror_velocity.")


def run(biosph, case, out, steps):
    subprocess.run([biosph, "run", str(case), "--out", str(out), "--threads", "2",
                    "--set", f"run.max_steps={steps}"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    found = list(pathlib.Path(out).glob("*_checkpoint.h5"))
    if len(found) != 1:
        raise RuntimeError(f"{out}: expected one checkpoint, found {found}")
    return found[0]


def arrays(path):
    with h5py.File(path, "r") as f:
        g = f["/checkpoint/arrays"]
        data = {k: np.array(g[k]) for k in g}
        attrs = {k: f["/checkpoint"].attrs[k] for k in f["/checkpoint"].attrs}
    return data, attrs


def monitor_columns(directory):
    """The monitor CSV as column name (without units) -> the values as written."""
    found = list(pathlib.Path(directory).glob("*_monitor.csv"))
    if len(found) != 1:
        return {}
    with open(found[0]) as f:
        rows = [line.rstrip("\n").split(",") for line in f]
    names = [h.split(" [")[0] for h in rows[0]]
    return {n: [r[k] for r in rows[1:]] for k, n in enumerate(names)}


def compare_monitors(old_dir, new_dir):
    a, b = monitor_columns(old_dir), monitor_columns(new_dir)
    problems = []
    for name in sorted(set(a) | set(b)):
        if name not in a or name not in b:
            only = a if name in a else b
            # a module the case does not run no longer writes its empty columns
            if not all(v in ("0", "nan", "-nan") for v in only[name]):
                problems.append(f"monitor column {name}: only in the "
                                f"{'old' if name in a else 'new'}, and not empty")
        elif a[name] != b[name]:
            x = np.array(a[name], dtype=float)
            y = np.array(b[name], dtype=float)
            scale = np.nanmax(np.abs(x)) if np.any(np.isfinite(x)) else 0.0
            same_nan = np.array_equal(np.isnan(x), np.isnan(y))
            worst = np.nanmax(np.abs(x - y)) if len(x) == len(y) else np.inf
            if len(x) != len(y) or not same_nan or worst > 1e-12 * scale:
                problems.append(f"monitor column {name}: values differ (largest difference "
                                f"{worst:.3g} against {scale:.3g})")
    return problems


def compare(old, new):
    a, a_attrs = arrays(old)
    b, b_attrs = arrays(new)
    problems = []
    for name in sorted(set(a) | set(b)):
        if name in a and name in b:
            if a[name].dtype != b[name].dtype or a[name].shape != b[name].shape:
                problems.append(f"{name}: {a[name].dtype}{a[name].shape} against "
                                f"{b[name].dtype}{b[name].shape}")
            elif a[name].tobytes() != b[name].tobytes():
                diff = np.max(np.abs(a[name].astype(float) - b[name].astype(float)))
                problems.append(f"{name}: differs (largest difference {diff:.3g})")
        else:
            only = a if name in a else b
            if np.any(only[name] != 0) and not name.startswith(START_VALUED):
                problems.append(f"{name}: only in the {'old' if name in a else 'new'} "
                                "checkpoint, and not all zeros")
    for key in ("time", "steps", "moved", "rebuilds"):
        ka = [k for k in a_attrs if k.endswith(key)]
        for k in ka:
            if k in b_attrs and np.any(a_attrs[k] != b_attrs[k]):
                problems.append(f"attribute {k}: {a_attrs[k]} against {b_attrs[k]}")
    return problems, len(set(a) & set(b))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--old", required=True, help="the biosph executable before the change")
    p.add_argument("--new", required=True, help="the biosph executable after it")
    p.add_argument("--root", default=str(pathlib.Path(__file__).resolve().parents[2]))
    p.add_argument("--steps", type=int, default=40)
    p.add_argument("--cases", nargs="*", help="case files (default: tools/cases/*.toml)")
    args = p.parse_args()
    cases = [pathlib.Path(c) for c in args.cases] if args.cases else sorted(
        (pathlib.Path(args.root) / "tools" / "cases").glob("*.toml"))
    failed = 0
    with tempfile.TemporaryDirectory() as work:
        for case in cases:
            old = run(args.old, case, pathlib.Path(work) / "old" / case.stem, args.steps)
            new = run(args.new, case, pathlib.Path(work) / "new" / case.stem, args.steps)
            problems, common = compare(old, new)
            problems += compare_monitors(old.parent, new.parent)
            status = "same bits" if not problems else "DIFFERENT"
            print(f"{case.name}: {status} after {args.steps} steps ({common} datasets compared)")
            for line in problems:
                print("    " + line)
            failed += bool(problems)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
