#!/usr/bin/python3
"""The resolution study of example 3.1 (the FSI issue's verification 4), as a tool: runs the
case at several particle spacings, then checks what the issue asks of it. Run with Debian's
python3 (/usr/bin/python3), which has h5py and numpy.

    example_3_1_resolution.py --dx 3e-6 1.5e-6 --end-time 3 --out runs/study
                              [--biosph build/tools/biosph] [--threads 2] [--set key=value ...]

Each spacing runs in OUT/dx_<um>um. A run that finished (same case, end time and overrides)
is reused, and one that was stopped with a checkpoint is resumed, so a long study can go on
over several sittings. Then, for each spacing:

- the settled pressure: the largest |p - rho g (H - y)| over every fluid and block particle
  in the channel (y > 0: the anchored root below is in the wall's place), corners included,
  in the snapshot at the end of the settle phase, in % of rho g H (the issue: within 2 %);
- the tip displacement at each snapshot time all runs share, and at the end;
- between successive spacings, the change of the tip displacement at the end, relative to
  the finer run (the issue: below 10 % at steady state; the study says whether each run
  ended on the case's stop rule, i.e. steady, or at the end time).

It writes OUT/resolution_study.txt (the same table it prints) and OUT/tip_displacement.png
(the runs' tips overlaid), and exits 0 when every check holds, 1 when one does not, 2 on a bad
command line or a failed run.
"""
import argparse
import csv
import glob
import os
import subprocess
import sys

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CASE = os.path.join(ROOT, "tools/cases/example_3_1_block_in_couette.toml")
NAME = "example_3_1"  # the case's case.name: the files it writes
RHO, G, DEPTH = 1000.0, 9.81, 3e-4  # the case's fluid density, gravity and channel depth
FLUID, BIOFILM = 0, 1
PRESSURE_BOUND, TIP_BOUND = 0.02, 0.10  # the issue's: 2 % of rho g H, 10 % between spacings


def fail(message):
    print(f"example_3_1_resolution: {message}", file=sys.stderr)
    sys.exit(2)


def run_dir(out, dx):
    return os.path.join(out, f"dx_{dx * 1e6:g}um")


def ensure_run(args, dx):
    """Runs, resumes or reuses the run at spacing dx; returns how it ended."""
    d = run_dir(args.out, dx)
    marker = os.path.join(d, "study_finished.txt")
    # what decides the result: a run of another case, end time or overrides is not reused
    wanted = f"case {os.path.abspath(args.case)} end_time {args.end_time!r} sets {args.set!r}\n"
    if os.path.exists(marker) and open(marker).readline() == wanted:
        print(f"== dx = {dx:g} m: reusing the finished run in {d}", flush=True)
        return open(marker).read().splitlines()[1]
    cmd = [args.biosph, "run", args.case, "--out", d, "--threads", str(args.threads),
           "--set", f"resolution.dx={dx!r}", "--set", f"run.end_time={args.end_time!r}",
           "--set", f"output.checkpoint_every={args.checkpoint_every!r}"]
    for s in args.set:
        cmd += ["--set", s]
    checkpoint = os.path.join(d, f"{NAME}_checkpoint.h5")
    if os.path.exists(checkpoint):
        cmd += ["--resume", checkpoint]
        print(f"== dx = {dx:g} m: resuming from {checkpoint}", flush=True)
    else:
        print(f"== dx = {dx:g} m: running into {d}", flush=True)
    r = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)
    print(r.stdout, end="", flush=True)
    if r.returncode != 0:
        fail(f"the run at dx = {dx:g} m failed (exit {r.returncode}); its output is in {d}")
    # a run that exits 0 before its end time was ended by the last phase's stop rule
    last = read_monitor(d)["time"][-1]
    ended = "steady (the stop rule)" if last < args.end_time * (1 - 1e-9) else "at the end time"
    with open(marker, "w") as f:
        f.write(wanted + ended + "\n")
    return ended


def read_monitor(d):
    with open(os.path.join(d, f"{NAME}_monitor.csv")) as f:
        rows = list(csv.reader(f))
    names = [h.split(" [")[0] for h in rows[0]]
    data = np.array(rows[1:], float)
    return {n: data[:, i] for i, n in enumerate(names)}


def settled_pressure_error(d, settled_time):
    """Largest |p - rho g (H - y)| / (rho g H) over fluid and block at the settled snapshot."""
    best = None
    for path in glob.glob(os.path.join(d, "snapshots", "*.h5")):
        with h5py.File(path, "r") as f:
            t = float(f["snapshot"].attrs["time"])
            if best is None or abs(t - settled_time) < abs(best[0] - settled_time):
                best = (t, path)
    if best is None or abs(best[0] - settled_time) > 1e-9 + 1e-6 * settled_time:
        fail(f"{d} has no snapshot at t = {settled_time:g} s (the end of the settle phase)")
    with h5py.File(best[1], "r") as f:
        g = f["snapshot"]
        x, p, phase = g["position"][()], g["pressure"][()], g["phase"][()]
    # the block's anchored root sits below y = 0 in the bottom wall's place, and like the wall
    # it is not part of the hydrostatic state the issue checks
    inside = ((phase == FLUID) | (phase == BIOFILM)) & (x[:, 1] > 0)
    error = np.abs(p - RHO * G * (DEPTH - x[:, 1]))[inside]
    return error.max() / (RHO * G * DEPTH)


def tip_at(monitor, t):
    """The tip at sample time t (one of the times every run shares)."""
    i = int(np.argmin(np.abs(monitor["time"] - t)))
    return monitor["tip_displacement_x"][i], monitor["tip_displacement_y"][i]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dx", type=float, nargs="+", required=True, help="spacings [m]")
    ap.add_argument("--end-time", type=float, required=True, help="run.end_time [s]")
    ap.add_argument("--out", required=True)
    ap.add_argument("--case", default=CASE)
    ap.add_argument("--biosph", default=os.path.join(ROOT, "build/tools/biosph"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--checkpoint-every", type=float, default=0.01, help="[s]")
    ap.add_argument("--settled-time", type=float, default=0.01,
                    help="end of the case's settle phase [s]")
    ap.add_argument("--set", action="append", default=[], help="more case overrides")
    args = ap.parse_args()
    if any(not dx > 0 for dx in args.dx) or len(set(args.dx)) != len(args.dx):
        fail(f"--dx needs distinct spacings > 0, got {args.dx}")
    if not args.end_time > args.settled_time:
        fail(f"--end-time {args.end_time:g} s must be after the settle phase "
             f"({args.settled_time:g} s)")
    if not os.access(args.biosph, os.X_OK):
        fail(f"no biosph executable at {args.biosph} (build first, or pass --biosph)")
    args.dx = sorted(args.dx, reverse=True)  # coarse to fine
    os.makedirs(args.out, exist_ok=True)

    ended = {dx: ensure_run(args, dx) for dx in args.dx}
    monitors = {dx: read_monitor(run_dir(args.out, dx)) for dx in args.dx}
    lines, ok = [], True
    lines.append(f"example 3.1 resolution study, run.end_time = {args.end_time:g} s, "
                 f"overrides {args.set}")
    lines.append("")
    lines.append("settled pressure (t = %g s), largest |p - rho g (H - y)| over fluid and "
                 "block in the channel, %% of rho g H (bound %g %%):"
                 % (args.settled_time, 100 * PRESSURE_BOUND))
    for dx in args.dx:
        e = settled_pressure_error(run_dir(args.out, dx), args.settled_time)
        ok &= e < PRESSURE_BOUND
        lines.append(f"  dx = {dx * 1e6:g} um: {100 * e:.2f} %" +
                     ("" if e < PRESSURE_BOUND else "  FAILS"))
    lines.append("")
    lines.append("tip displacement (x, y) [um] at the times all runs share:")
    shared = None
    for m in monitors.values():
        times = {round(t, 9) for t in m["time"]}
        shared = times if shared is None else shared & times
    step = max(args.settled_time, 0.1 * args.end_time)
    marks = sorted(t for t in shared if t > 0 and abs(t / step - round(t / step)) < 1e-6)
    lines.append("  t [s]    " + "".join(f"{f'dx = {dx * 1e6:g} um':>22}" for dx in args.dx))
    for t in marks:
        cells = []
        for dx in args.dx:
            x, y = tip_at(monitors[dx], t)
            cells.append(f"({x * 1e6:7.2f}, {y * 1e6:6.2f})")
        lines.append(f"  {t:<8g}" + "".join(f"{c:>22}" for c in cells))
    lines.append("")
    lines.append("at the end of each run, and the change from the next coarser spacing "
                 "(bound %g %% at steady state):" % (100 * TIP_BOUND))
    previous = None
    for dx in args.dx:
        m = monitors[dx]
        t, x, y = m["time"][-1], m["tip_displacement_x"][-1], m["tip_displacement_y"][-1]
        line = f"  dx = {dx * 1e6:g} um: t = {t:g} s, ended {ended[dx]}, tip ({x * 1e6:.2f}, " \
               f"{y * 1e6:.2f}) um, tip's mean speed {m['tip_speed'][-1]:.2g} m/s"
        if previous is not None:
            change = np.hypot(x - previous[0], y - previous[1]) / np.hypot(x, y)
            steady = "steady" in ended[dx] and "steady" in previous[2]
            line += f"; change {100 * change:.1f} %"
            if steady:
                ok &= change < TIP_BOUND
                line += "" if change < TIP_BOUND else "  FAILS"
            else:
                line += " (not both steady: not checked)"
        lines.append(line)
        previous = (x, y, ended[dx])
    report = "\n".join(lines) + "\n"
    print(report, end="")
    with open(os.path.join(args.out, "resolution_study.txt"), "w") as f:
        f.write(report)
    png = os.path.join(args.out, "tip_displacement.png")
    plot = ["/usr/bin/python3", os.path.join(ROOT, "tools/plot/biosph_plot.py"), "monitor"]
    plot += [os.path.join(run_dir(args.out, dx), f"{NAME}_monitor.csv") for dx in args.dx]
    plot += ["--columns", "tip_displacement_x,tip_displacement_y,tip_speed",
             "--labels", ",".join(f"dx = {dx * 1e6:g} um" for dx in args.dx), "-o", png]
    if subprocess.run(plot).returncode != 0:
        fail("the tip displacement plot failed")
    print(f"wrote {os.path.join(args.out, 'resolution_study.txt')} and {png}")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
