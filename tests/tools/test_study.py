#!/usr/bin/python3
"""The example 3.1 resolution study tool (tools/studies/example_3_1_resolution.py) end to end,
coarse (label tools). Run by CTest with Debian's python3:

    test_study.py --biosph BUILD/tools/biosph --root SOURCE --work SCRATCH

Checks: bad arguments exit 2 naming the problem; two coarse spacings (6 and 5 um) run through
the settle phase and the study reports their settled pressure within the issue's 2 % of
rho g H (epsilon = 0.3: at 6 um the case's 0.6 puts a row-by-row pressure pattern of 7 % into
the block's base, docs/fsi.md), tabulates the tip at the snapshot time both share, writes its
report and plot; a second call reuses both finished runs and reports the same numbers.
"""
import os
import re
import subprocess

from checks import arguments, check, finish


def main():
    a = arguments()
    study = ["/usr/bin/python3", os.path.join(a.root, "tools/studies/example_3_1_resolution.py"),
             "--biosph", a.biosph, "--threads", "1"]

    def run(extra):
        return subprocess.run(study + extra, capture_output=True, text=True)

    r = run(["--dx", "6e-6", "0", "--end-time", "0.0101", "--out", a.work])
    check(r.returncode == 2 and "spacings > 0" in r.stderr,
          "a zero spacing exits 2: " + r.stderr.strip())
    r = run(["--dx", "6e-6", "--end-time", "0.005", "--out", a.work])
    check(r.returncode == 2 and "after the settle phase" in r.stderr,
          "an end time inside the settle phase exits 2: " + r.stderr.strip())
    r = run(["--dx", "6e-6", "--end-time", "0.0101", "--out", a.work,
             "--biosph", os.path.join(a.work, "nothing")])
    check(r.returncode == 2 and "no biosph executable" in r.stderr,
          "a missing executable exits 2: " + r.stderr.strip())

    args = ["--dx", "6e-6", "5e-6", "--end-time", "0.0101", "--out", a.work,
            "--set", "solid.stress_epsilon=0.3"]
    r = run(args)
    print(r.stdout[-2500:], r.stderr[-1000:])
    check(r.returncode == 0, f"the study at 6 and 5 um exits 0 ({r.returncode})")
    errors = [float(e) for e in re.findall(r"dx = [65] um: ([0-9.]+) %", r.stdout)]
    check(len(errors) == 2 and max(errors) < 2, f"settled pressure within 2 % of rho g H: {errors}")
    check(re.search(r"^  0\.01 +\( *-?[0-9.]+, *-?[0-9.]+\) +\( *-?[0-9.]+, *-?[0-9.]+\)$",
                    r.stdout, re.M) is not None, "the tip of both runs at t = 0.01 s tabulated")
    check("not both steady: not checked" in r.stdout,
          "runs that stopped at the end time are not judged as steady")
    report = os.path.join(a.work, "resolution_study.txt")
    png = os.path.join(a.work, "tip_displacement.png")
    check(os.path.exists(report) and os.path.getsize(png) > 10000, "report and plot written")
    first = open(report).read() if os.path.exists(report) else ""

    r = run(args)
    check(r.returncode == 0 and r.stdout.count("reusing the finished run") == 2,
          "a second call reuses both finished runs")
    check(os.path.exists(report) and open(report).read() == first, "and reports the same numbers")

    finish("study")


if __name__ == "__main__":
    main()
