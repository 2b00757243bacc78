#!/usr/bin/python3
"""The plate's continuum reference (tools/studies/plate_continuum.py) against what beam
theory says of it (label tools). Run by CTest with Debian's python3:

    test_plate_continuum.py --biosph BUILD/tools/biosph --root SOURCE --work SCRATCH

Checks: a slender plate (L / t = 50) comes to Euler-Bernoulli within 0.5 % (shear adds
8 (t/L)^2 / (kappa (1 - nu)) = 0.5 % by Timoshenko's estimate, less with the ends held); the
L / t = 20 plate of the issue lies above Euler-Bernoulli and below Timoshenko's 3.4 %, and a
mesh twice as fine raises it (displacement elements are too stiff, and less so when finer)
by less than 0.5 % (measured 0.2 %); a bad command line exits 2.
"""
import os
import re
import subprocess

from checks import arguments, check, finish


def main():
    a = arguments()
    tool = ["/usr/bin/python3", os.path.join(a.root, "tools/studies/plate_continuum.py")]

    def ratio(extra):
        r = subprocess.run(tool + extra, capture_output=True, text=True)
        m = re.search(r"top +[0-9.]+ mm = ([0-9.]+) of Euler-Bernoulli", r.stdout)
        check(r.returncode == 0 and m is not None, f"{' '.join(extra)} runs: {r.stdout.strip()}")
        return float(m.group(1)) if m else float("nan")

    slender = ratio(["--span", "2.5", "--elements", "100", "2"])
    check(1 < slender < 1.005, f"L / t = 50: {slender} of Euler-Bernoulli, within 0.5 % above")
    coarse = ratio(["--elements", "40", "2"])
    fine = ratio(["--elements", "80", "4"])
    check(1 < fine < 1.0343, f"L / t = 20: {fine} of Euler-Bernoulli, between it and Timoshenko")
    check(coarse < fine < coarse * 1.005, f"mesh 40 x 2 -> 80 x 4: {coarse} -> {fine}")
    r = subprocess.run(tool + ["--poisson", "0.5"], capture_output=True, text=True)
    check(r.returncode == 2 and "Poisson ratio" in r.stderr,
          "nu = 0.5 exits 2: " + r.stderr.strip().splitlines()[-1])
    finish("plate continuum")


if __name__ == "__main__":
    main()
