#!/usr/bin/python3
"""The biosph command line as a user runs it (label tools). Run by CTest with Debian's python3:

    test_cli.py --biosph BUILD/tools/biosph --root SOURCE --work SCRATCH

Checks: --help and info; `check` on every shipped case; a short `run` of a shipped case writes
its snapshots, the XDMF index (parsed, every DataItem found in its HDF5 file with the same
shape) and the monitor CSV (header with units); bad command lines and broken case files exit 2
with the file and key named; an unwritable output directory exits 1 naming the path; SIGINT
stops a run with exit 130 after writing the state at the interrupt and a checkpoint; a run to
2T equals a run to T, checkpoint, resume to 2T bit for bit; damaged, truncated and foreign
checkpoints are refused with exit 2; a checkpoint from before interface_acceleration resumes.
"""
import csv
import glob
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import h5py
import numpy as np

from checks import arguments, check, finish


def run(cmd, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


def read_monitor(path):
    """The monitor CSV's rows (header first) and its column names without units."""
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows, [h.split(" [")[0] for h in rows[0]]


def checkpoint_checksum(f):
    """io/src/checkpoint.cpp's FNV-1a over a checkpoint's text, reals, counts and arrays."""
    h = 1469598103934665603
    def mix(data):
        nonlocal h
        for b in data:
            h = ((h ^ b) * 1099511628211) & 0xFFFFFFFFFFFFFFFF
    g = f["checkpoint"]
    attrs = {k: g.attrs[k] for k in g.attrs}
    def values(prefix):
        return sorted((k[len(prefix):], v) for k, v in attrs.items() if k.startswith(prefix))
    for k, v in values("text:"):
        text = v.decode() if isinstance(v, bytes) else str(v)
        mix(k.encode())
        mix(text.split("\0")[0].encode())
    for k, v in values("real:"):
        mix(k.encode())
        mix(np.float64(v).tobytes())
    for k, v in values("count:"):
        mix(k.encode())
        mix(np.uint64(v).tobytes())
    types = {np.dtype("float32"): 0, np.dtype("float64"): 1, np.dtype("uint8"): 2,
             np.dtype("uint64"): 3}
    arrays = g["arrays"]
    for name in sorted(arrays):
        data = arrays[name][()]
        mix(name.encode())
        mix(bytes([types[data.dtype]]))
        mix(data.astype(data.dtype.newbyteorder("<")).tobytes())
    return h


def without_field(path, prefix):
    """Deletes a checkpoint's arrays named prefix* and re-signs it, as an older build wrote it."""
    with h5py.File(path, "r+") as f:
        check(checkpoint_checksum(f) == int(f["checkpoint"].attrs["checksum"]),
              "the test's copy of the checkpoint checksum agrees with the file's")
        for name in [n for n in f["checkpoint/arrays"] if n.startswith(prefix)]:
            del f["checkpoint/arrays"][name]
        f["checkpoint"].attrs["checksum"] = np.uint64(checkpoint_checksum(f))


def main():
    a = arguments()
    exe, cases = a.biosph, sorted(glob.glob(os.path.join(a.root, "tools/cases/*.toml")))

    r = run([exe, "--help"])
    check(r.returncode == 0 and "run" in r.stdout and "check" in r.stdout, "biosph --help")
    for sub in ("run", "check", "keys", "info"):
        r = run([exe, sub, "--help"])
        check(r.returncode == 0 and "Usage" in r.stdout, f"biosph {sub} --help")
    r = run([exe, "info"])
    check(r.returncode == 0 and "SIMD instruction set" in r.stdout and "HDF5" in r.stdout,
          "biosph info names the SIMD set and the dependencies")
    r = run([exe, "keys"])
    check(r.returncode == 0 and "## fluid" in r.stdout and "| `viscosity` |" in r.stdout,
          "biosph keys prints the key tables")
    doc = os.path.join(a.work, "case-file.md")
    with open(os.path.join(a.root, "docs/case-file.md")) as f:
        text = f.read()
    with open(doc, "w") as f:
        f.write(text.replace("<!-- keys: run -->\n", "<!-- keys: run -->\n| stale |\n", 1))
    r = run([exe, "keys", "--doc", doc])
    check(r.returncode == 0 and "rewritten" in r.stdout and open(doc).read() == text,
          "biosph keys --doc rewrites a stale table back to the build's")
    with open(doc, "w") as f:
        f.write(text.replace("<!-- keys: run -->", "<!-- keys: runn -->", 1))
    r = run([exe, "keys", "--doc", doc])
    check(r.returncode == 2 and "unknown section 'runn'" in r.stderr,
          "biosph keys --doc refuses an unknown section and names it")
    r = run([exe, "frobnicate"])
    check(r.returncode == 2, f"an unknown command exits 2 (got {r.returncode})")
    r = run([exe, "run", "/nonexistent.toml"])
    check(r.returncode == 2 and "nonexistent.toml" in (r.stdout + r.stderr),
          "a missing case file exits 2 and names it")

    check(len(cases) >= 3, f"shipped cases found: {len(cases)}")
    for c in cases:
        r = run([exe, "check", c])
        check(r.returncode == 0 and "particles:" in r.stdout and "first time step" in r.stdout,
              f"biosph check {os.path.basename(c)}")

    # the plate's solid sub-cycled: the fluid's step (c0 = 44.3 m/s against the plate's P-wave
    # speed of 706 m/s on h = 1.2 dx) holds ceil(8.47e-5 / 4.25e-6) = 20 of the solid's
    plate = os.path.join(a.root, "tools/cases/plate_under_water_column.toml")
    r = run([exe, "check", plate, "--set", 'solid.formulation="total_lagrangian"',
             "--set", "solid.h_over_dx=1.2", "--set", "solid.sub_cycle=true"])
    check(r.returncode == 0 and "solid.sub_cycle = true" in r.stdout
          and "the step's rule (the solid is sub-cycled) = 44.29" in r.stdout
          and "the solid taking 20 steps in each" in r.stdout,
          "biosph check of the sub-cycled plate prints the fluid's step and the substeps")

    broken = os.path.join(a.root, "tests/io/broken/unknown_key.toml")
    r = run([exe, "check", broken])
    check(r.returncode == 2 and "unknown_key.toml:14: fluid.viscosty" in r.stderr
          and "did you mean 'fluid.viscosity'" in r.stderr,
          "a case with a typo exits 2 with file, line, key and the suggestion")
    r = run([exe, "check", cases[0], "--set", "fluid.viscosity=-1"])
    check(r.returncode == 2 and "fluid.viscosity: must be >= 0" in r.stderr,
          "--set with a negative viscosity exits 2 naming the key")

    # a biofilm body listed after the fluid that fills its place is refused before any work
    example = os.path.join(a.root, "tools/cases/example_3_1_block_in_couette.toml")
    text = open(example).read()
    start = text.index("[[geometry]]\nname = \"block\"")
    end = text.index("[[geometry]]", text.index("[[geometry]]\nname = \"root\"") + 1)
    fluid_end = text.index("[[geometry]]", end + 1)
    swapped = text[:start] + text[end:fluid_end] + text[start:end] + text[fluid_end:]
    bad = os.path.join(a.work, "biofilm_after_fluid.toml")
    open(bad, "w").write(swapped)
    r = run([exe, "check", bad])
    check(r.returncode == 2 and "(biofilm \"block\") overlaps" in r.stderr
          and "list biofilm bodies before the fluid" in r.stderr,
          "a biofilm body inside an earlier fluid box exits 2: " + r.stderr.strip()[:120])

    # a total-Lagrangian solid that nothing anchors, in a case with walls, is warned about:
    # walls do not act on it (docs/solid.md)
    loose = os.path.join(a.work, "loose_block.toml")
    open(loose, "w").write(text.replace("anchored = true", "anchored = false"))
    r = run([exe, "run", loose, "--out", os.path.join(a.work, "loose"), "--set",
             "resolution.dx=6e-6", "--set", "run.max_steps=1"])
    check(r.returncode == 0 and "walls do not act on the solid" in r.stderr,
          "an unanchored total-Lagrangian solid beside walls is warned about")
    r = run([exe, "run", example, "--out", os.path.join(a.work, "anchored"), "--set",
             "resolution.dx=6e-6", "--set", "run.max_steps=1"])
    check(r.returncode == 0 and "walls do not act" not in r.stderr,
          "the anchored block of example 3.1 is not warned about")

    # geometry faces go to the lattice: at 24 across the plate's 0.03 m clamp is 14.4 dx wide;
    # filled from its own lower face it left 1.4 dx to the plate. Now the row runs at dx across
    # both joints, and the run says which faces it moved
    plate = os.path.join(a.root, "tools/cases/plate_dry_twin.toml")
    out_plate = os.path.join(a.work, "plate_24")
    dx = 0.05 / 24
    r = run([exe, "run", plate, "--out", out_plate, "--set", f"resolution.dx={dx!r}",
             "--set", "run.max_steps=1"])
    check(r.returncode == 0 and 'note: geometry[1] "clamp_left": face x- -0.03 m is -14.4 dx'
          in r.stderr, "a face moved to the lattice is named: " + r.stderr.strip()[:200])
    with h5py.File(sorted(glob.glob(os.path.join(out_plate, "snapshots/*.h5")))[0], "r") as f:
        x = f["snapshot"]["position"][()]
    row = np.sort(x[np.abs(x[:, 1] - x[:, 1].min()) < 0.1 * dx, 0])
    gaps = np.diff(row) / dx
    check(len(row) == 480 + 2 * 14 and np.allclose(gaps, 1, rtol=0, atol=1e-9),
          f"clamps and plate tile the bottom row at dx ({len(row)} particles, spacings "
          f"{gaps.min():.3f}-{gaps.max():.3f} dx)")

    # a short coupled run (example 3.1, coarse) writes the tip displacement into the monitor
    out31 = os.path.join(a.work, "example_3_1")
    r = run([exe, "run", example, "--out", out31, "--set", "resolution.dx=6e-6",
             "--set", "run.end_time=0.002", "--set", "output.monitor_every=0.001"])
    check(r.returncode == 0, "example 3.1, coarse, runs: " + r.stderr.strip()[-200:])
    rows, names = read_monitor(os.path.join(out31, "example_3_1_monitor.csv"))
    tip = [float(row[names.index("tip_displacement_y")]) for row in rows[1:]]
    check(len(tip) == 3 and all(np.isfinite(tip)) and max(abs(t) for t in tip) < 6e-7,
          f"example 3.1 monitor: the tip is tracked and stays within 0.1 dx while settling {tip}")
    # tip_speed: the tip's mean speed since the previous sample (none at the first)
    col = {n: np.array([float(row[names.index(n)]) for row in rows[1:]])
           for n in ("time", "tip_displacement_x", "tip_displacement_y", "tip_speed")}
    moved = np.hypot(np.diff(col["tip_displacement_x"]), np.diff(col["tip_displacement_y"]))
    expected = moved / np.diff(col["time"])
    check(np.isnan(col["tip_speed"][0]) and np.allclose(col["tip_speed"][1:], expected,
                                                        rtol=1e-12, atol=0),
          f"the monitor's tip_speed is the tip's mean speed between samples {col['tip_speed']}")
    # dt is the rule's step: between two samples k steps cover the interval, k - 1 of them
    # full ones and the last shortened to land on the sample (the shortened one is not shown)
    t, steps, dt = ([float(row[names.index(n)]) for row in rows[1:]] for n in ("time", "step", "dt"))
    spans = [(t[i] - t[i - 1], steps[i] - steps[i - 1], dt[i]) for i in range(1, len(t))]
    check(spans and all(span / k * (1 - 1e-9) <= d and (k - 1) * d < span * (1 + 1e-9)
                        for span, k, d in spans),
          f"the monitor's dt is the rule's step, not the shortened last one: {spans}")
    # a tip that crosses a periodic face: a free block gliding at 1 m/s along the periodic x
    # of a 0.1 m box crosses x = 0.1 at t = 0.015 s; its displacement goes on as 1 m/s * t,
    # past half the period (0.08 m at the end), and its speed stays 1 m/s (the old monitor
    # jumped by the period; a nearest image of the start alone would wrap at 0.05 m)
    drift = os.path.join(a.work, "drift.toml")
    open(drift, "w").write("""[case]
name = "drift"
dimension = 2
[domain]
lower = [0.0, 0.0]
upper = [0.1, 0.05]
periodic = [true, false]
[resolution]
dx = 0.005
[solid]
density = 1000.0
youngs_modulus = 1.0e4
[[geometry]]
type = "box"
phase = "biofilm"
lower = [0.07, 0.01]
upper = [0.09, 0.03]
velocity = [1.0, 0.0]
[run]
end_time = 0.08
[output]
every = 0.08
monitor_every = 0.01
""")
    r = run([exe, "run", drift, "--out", os.path.join(a.work, "drift")])
    rows, names = read_monitor(os.path.join(a.work, "drift", "drift_monitor.csv"))
    col = {n: np.array([float(row[names.index(n)]) for row in rows[1:]])
           for n in ("time", "tip_displacement_x", "tip_speed")}
    check(r.returncode == 0 and len(col["time"]) == 9
          and np.allclose(col["tip_displacement_x"], col["time"], rtol=0, atol=1e-12)
          and np.allclose(col["tip_speed"][1:], 1.0, rtol=1e-10, atol=0),
          f"a tip across a periodic face: displacement {col['tip_displacement_x']}, speed "
          f"{col['tip_speed']}")

    # the hydrostatic split changes what the sums carry, not what the user reads: the
    # snapshots hold the full pressure, at t = 0 the same as without the split, and after 1 ms
    # of settling within 1 % of rho g (H - y) at every fluid and block particle (measured:
    # 0.4 %; without the split 38 %, next to the block's root)
    runs = {}
    for split in ("false", "true"):
        o = os.path.join(a.work, "split_" + split)
        r = run([exe, "run", example, "--out", o, "--set", "resolution.dx=6e-6",
                 "--set", "run.end_time=0.001", "--set", "forces.hydrostatic_split=" + split])
        check(r.returncode == 0, f"example 3.1 with hydrostatic_split = {split} runs")
        runs[split] = []
        for path in sorted(glob.glob(os.path.join(o, "snapshots/*.h5"))):
            with h5py.File(path, "r") as f:
                g = f["snapshot"]
                runs[split].append({k: g[k][()] for k in ("id", "pressure", "phase", "position")})
    first, split_first, split_last = runs["false"][0], runs["true"][0], runs["true"][-1]
    by_id = np.empty_like(split_first["pressure"])
    by_id[split_first["id"]] = split_first["pressure"]
    check(np.array_equal(by_id[first["id"]], first["pressure"]),
          "with the split the t = 0 snapshot holds the full pressure, as without it")
    rho_g_H = 1000 * 9.81 * 3e-4
    moving = split_last["phase"] != 2
    error = np.abs(split_last["pressure"] - 1000 * 9.81 * (3e-4 - split_last["position"][:, 1]))
    check(error[moving].max() < 0.01 * rho_g_H,
          f"with the split the settling pressure is hydrostatic within 1 % of rho g H "
          f"({100 * error[moving].max() / rho_g_H:.2f} %)")
    # a study overlays its runs' monitors, one line per file
    overlay = ["/usr/bin/python3", os.path.join(a.root, "tools/plot/biosph_plot.py"), "monitor"]
    monitors = [os.path.join(a.work, "split_" + s, "example_3_1_monitor.csv")
                for s in ("false", "true")]
    png = os.path.join(a.work, "overlay.png")
    r = run(overlay + monitors + ["--columns", "tip_displacement_y,biofilm_max_speed",
                                  "--labels", "full p,split", "-o", png])
    check(r.returncode == 0 and os.path.getsize(png) > 10000, "two monitors overlaid in one PNG")
    r = run(overlay + monitors + ["--labels", "one", "-o", png])
    check(r.returncode != 0 and "1 labels for 2 monitor files" in r.stderr,
          "a label count that does not match the files is refused")
    # Fig. 6 of a periodic channel: the fluid's map spans the period, end to end, with no hole
    # at either end (the periodic images fill them); the biofilm block's own cells are masked
    last = sorted(glob.glob(os.path.join(a.work, "split_true", "snapshots/*.h5")))[-1]
    r = run([overlay[0], overlay[1], "flow", last, "-o", png])
    check(r.returncode == 0 and os.path.getsize(png) > 10000, "the flow (Fig. 6) PNG written")
    sys.path.insert(0, os.path.join(a.root, "tools/plot"))
    import biosph_plot
    with h5py.File(last, "r") as f:
        fields = {k: f["snapshot"][k][()] for k in ("position", "velocity", "phase")}
    gx, gy, u, _ = biosph_plot.fluid_velocity_grid(last, fields)
    inner = (gy > gy[0] + 12e-6) & (gy < gy[-1] - 12e-6)  # two spacings off the walls
    check(gx[0] == 0 and gx[-1] == 6e-4, f"the map spans the period: [{gx[0]}, {gx[-1]}] m")
    check(not np.ma.getmaskarray(u)[inner][:, [0, -1]].any(),
          "no hole in the map at the channel's periodic ends")
    block = (gx > 2.9e-4) & (gx < 3.1e-4)
    check(np.ma.getmaskarray(u)[inner][:, block].any(), "the block is no fluid on the map")

    # a short run of the Poiseuille case writes everything it promises
    case = os.path.join(a.root, "tools/cases/poiseuille.toml")
    out = os.path.join(a.work, "poiseuille")
    r = run([exe, "run", case, "--out", out, "--threads", "2", "--set", "run.end_time=0.05"])
    check(r.returncode == 0 and "finished" in r.stdout, "biosph run poiseuille (t = 0.05)")
    snaps = sorted(glob.glob(os.path.join(out, "snapshots/*.h5")))
    check(len(snaps) == 4, f"snapshots at t = 0, 0.0225, 0.045 and 0.05: {len(snaps)} files")
    check(not glob.glob(os.path.join(out, "**/*.tmp"), recursive=True), "no temporary file left")
    with h5py.File(snaps[-1], "r") as f:
        g = f["snapshot"]
        check(abs(g.attrs["time"] - 0.05) < 1e-12, "last snapshot at t = 0.05")
        check(g["velocity"].shape == (208, 3) and g["velocity"].attrs["units"] in (b"m/s", "m/s"),
              "velocity dataset: 208 particles x 3, units m/s")
        case_text = g.attrs["case"]
        case_text = case_text.decode() if isinstance(case_text, bytes) else case_text
        check("fluid.viscosity = 0.001 Pa s" in case_text, "the resolved case is an attribute")
        fluid = g["phase"][()] == 0
        u = g["velocity"][()][fluid, 0]
        check(np.all(u > 0) and u.max() < 2.5e-5, "the flow runs along +x, below the steady peak")
    xdmf = os.path.join(out, "poiseuille.xdmf")
    tree = ET.parse(xdmf)
    grids = tree.getroot().findall("./Domain/Grid/Grid")
    check(len(grids) == len(snaps), f"XDMF lists {len(grids)} time steps")
    ok = True
    for grid in grids:
        for item in grid.iter("DataItem"):
            path, dataset = item.text.strip().split(":")
            dims = tuple(int(d) for d in item.attrib["Dimensions"].split())
            with h5py.File(os.path.join(out, path), "r") as f:
                ok = ok and dataset in f and f[dataset].shape == dims
    check(ok, "every XDMF DataItem exists in its HDF5 file with the stated dimensions")
    times = [float(g.find("Time").attrib["Value"]) for g in grids]
    check(times == sorted(times) and abs(times[-1] - 0.05) < 1e-12, "XDMF times increase to 0.05")
    with open(os.path.join(out, "poiseuille_monitor.csv")) as f:
        rows = list(csv.reader(f))
    check(rows[0][0] == "time [s]" and "kinetic_energy [J/m]" in rows[0],
          "monitor CSV header carries units")
    mass = {round(float(r[5]), 12) for r in rows[1:]}
    check(len(rows) > 3 and len(mass) == 1, "monitor: fluid mass constant over the run")

    # probes: the centre-line probe against the series solution (VERIFICATION.md)
    with open(os.path.join(out, "poiseuille_probe_centre.csv")) as f:
        rows = list(csv.reader(f))
    check(rows[0][:5] == ["time [s]", "point", "x [m]", "y [m]", "velocity_x [m/s]"],
          "probe CSV header with units")
    t, u = float(rows[-1][0]), float(rows[-1][4])
    nu, F, L, y = 1e-6, 2e-4, 1e-3, 5e-4
    exact = F / (2 * nu) * y * (L - y) - sum(
        4 * F * L * L / (nu * np.pi**3 * k**3) * np.sin(k * np.pi * y / L)
        * np.exp(-k * k * np.pi**2 * nu * t / L**2) for k in range(1, 400, 2))
    check(abs(t - 0.05) < 1e-12 and abs(u - exact) < 0.02 * 2.5e-5,
          f"centre probe at t = {t}: u = {u:.4e} against the series {exact:.4e} (2 % of u_max)")
    with open(os.path.join(out, "poiseuille_probe_profile.csv")) as f:
        rows = list(csv.reader(f))
    check(len(rows) == 1 + 21 * 2, f"line probe: 21 points at t = 0 and 0.05 ({len(rows) - 1} rows)")

    # restart: run to 2T directly, and to T, checkpoint, resume to 2T: the same bits
    direct, split = os.path.join(a.work, "direct"), os.path.join(a.work, "split")
    r1 = run([exe, "run", case, "--out", direct, "--set", "run.end_time=0.09"])
    r2 = run([exe, "run", case, "--out", split, "--set", "run.end_time=0.045"])
    chk = os.path.join(split, "poiseuille_checkpoint.h5")
    saved = os.path.join(a.work, "saved_checkpoint.h5")
    shutil.copy(chk, saved)
    r3 = run([exe, "run", case, "--out", split, "--set", "run.end_time=0.09", "--resume", chk])
    check(r1.returncode == 0 and r2.returncode == 0 and r3.returncode == 0,
          "run to 2T, run to T, resume to 2T")
    with h5py.File(os.path.join(direct, "poiseuille_checkpoint.h5"), "r") as fa, \
            h5py.File(chk, "r") as fb:
        ga, gb = fa["checkpoint/arrays"], fb["checkpoint/arrays"]
        same = set(ga) == set(gb) and all(np.array_equal(ga[k][()], gb[k][()]) for k in ga)
        check(same and len(ga) > 15, f"restart is bit for bit: all {len(ga)} arrays equal")
        check(fa["checkpoint"].attrs["count:steps"] == fb["checkpoint"].attrs["count:steps"],
              "same number of steps")
    with open(os.path.join(direct, "poiseuille.xdmf")) as fa, \
            open(os.path.join(split, "poiseuille.xdmf")) as fb:
        check(fa.read() == fb.read(), "the XDMF series continues as if never stopped")
    # a checkpoint from before interface_acceleration (2026-12-21) resumes, the field as the
    # zeros it was, and ends at 2T as the direct run, bit for bit
    before = os.path.join(a.work, "before_sub_cycle")
    run([exe, "run", case, "--out", before, "--set", "run.end_time=0.045"])
    before_chk = os.path.join(before, "poiseuille_checkpoint.h5")
    without_field(before_chk, "interface_acceleration.")
    r = run([exe, "run", case, "--out", before, "--set", "run.end_time=0.09", "--resume",
             before_chk])
    check(r.returncode == 0, "a checkpoint without interface_acceleration resumes: " +
          (r.stderr.strip()[-160:] or "ok"))
    with h5py.File(os.path.join(direct, "poiseuille_checkpoint.h5"), "r") as fa, \
            h5py.File(before_chk, "r") as fb:
        ga, gb = fa["checkpoint/arrays"], fb["checkpoint/arrays"]
        same = set(ga) == set(gb) and all(np.array_equal(ga[k][()], gb[k][()]) for k in ga)
        check(same, "... and ends at 2T as the direct run, bit for bit")
    # output.* may change on resume: a new snapshot and checkpoint interval (the first run had
    # none) restart on their own multiples after T
    resched = os.path.join(a.work, "resched")
    run([exe, "run", case, "--out", resched, "--set", "run.end_time=0.045"])
    r = run([exe, "run", case, "--out", resched, "--set", "run.end_time=0.09", "--set",
             "output.every=0.02", "--set", "output.checkpoint_every=0.01", "--resume",
             os.path.join(resched, "poiseuille_checkpoint.h5")])
    check(r.returncode == 0 and "finished" in r.stdout,
          "resume with new output and checkpoint intervals: " + (r.stderr.strip()[:160] or "ok"))
    # damaged, truncated and foreign checkpoints are refused
    data = bytearray(open(saved, "rb").read())
    flipped = os.path.join(a.work, "flipped.h5")
    with h5py.File(saved, "r") as f: # a byte of the particles' data, which the checksum covers
        at = f["checkpoint/arrays/position.0"].id.get_offset() + 5
    data[at] ^= 0xFF
    open(flipped, "wb").write(data)
    r = run([exe, "run", case, "--out", os.path.join(a.work, "f"), "--resume", flipped])
    check(r.returncode == 2 and "not a usable checkpoint" in r.stderr,
          "a checkpoint with a flipped byte is refused: " + r.stderr.strip()[:120])
    truncated = os.path.join(a.work, "truncated.h5")
    open(truncated, "wb").write(open(saved, "rb").read()[: len(data) // 3])
    r = run([exe, "run", case, "--out", os.path.join(a.work, "t"), "--resume", truncated])
    check(r.returncode == 2 and "not a usable checkpoint" in r.stderr,
          "a truncated checkpoint is refused")
    r = run([exe, "run", case, "--out", os.path.join(a.work, "v"), "--resume", saved,
             "--set", "fluid.viscosity=2e-3"])
    check(r.returncode == 2 and "fluid.viscosity" in r.stderr,
          "a checkpoint of a different case is refused, naming the parameter")
    r = run([exe, "run", case, "--out", os.path.join(a.work, "p"), "--resume", saved,
             "--set", 'case.precision="float"'])
    check(r.returncode == 2 and "double" in r.stderr, "a checkpoint of another precision is refused")
    # a checkpoint of the older format 1 (cell keys of another layout; the checksum does not
    # cover the version) resumes with a fresh sort and a warning: at 2T it equals the direct
    # run to round-off (the viscous channel damps what a new summation order changes), in
    # another particle order; a format this build does not know is refused
    older = os.path.join(a.work, "older")
    run([exe, "run", case, "--out", older, "--set", "run.end_time=0.045"])
    older_chk = os.path.join(older, "poiseuille_checkpoint.h5")
    with h5py.File(older_chk, "r+") as f:
        f["checkpoint"].attrs["format_version"] = np.uint64(1)
    r = run([exe, "run", case, "--out", older, "--set", "run.end_time=0.09", "--resume", older_chk])
    check(r.returncode == 0 and "checkpoint format 1" in r.stderr and "sorted afresh" in r.stderr,
          "a format-1 checkpoint resumes with a warning: " + (r.stderr.strip()[:160] or "none"))
    with h5py.File(os.path.join(direct, "poiseuille_checkpoint.h5"), "r") as fa, \
            h5py.File(older_chk, "r") as fb:
        ga, gb = fa["checkpoint/arrays"], fb["checkpoint/arrays"]
        ia, ib = np.argsort(ga["id.0"][()]), np.argsort(gb["id.0"][()])
        va, vb = ga["velocity.0"][()][ia], gb["velocity.0"][()][ib]
        gap = np.abs(va - vb).max() / np.abs(va).max()
        check(fb["checkpoint"].attrs["format_version"] == 2 and gap < 1e-9,
              f"... and ends at 2T equal to the direct run to {gap:.1e} of max |u| (< 1e-9), "
              "written in format 2")
    with h5py.File(older_chk, "r+") as f:
        f["checkpoint"].attrs["format_version"] = np.uint64(3)
    r = run([exe, "run", case, "--out", older, "--set", "run.end_time=0.12", "--resume", older_chk])
    check(r.returncode == 2 and "format version 3, this build reads 1 to 2" in r.stderr,
          "a checkpoint of an unknown format is refused: " + r.stderr.strip()[:120])

    # a flux drive (docs/fsi.md, "The channel's flux") holds the flux of the periodic channel:
    # the same Poiseuille channel driven by its steady flux instead of its body force needs
    # that body force back, as the Stokes problem is linear (the body-force run's own flux is
    # the oracle: it carries the discretisation's error too), and within the discretisation's
    # error of the analytic a = 12 nu Q / H^3
    steady = os.path.join(a.work, "poiseuille_steady")
    r = run([exe, "run", case, "--out", steady, "--set", "run.end_time=1.0",
             "--set", "output.every=0.5"])
    check(r.returncode == 0, "the Poiseuille channel runs to its steady state (t = 1 s)")
    with h5py.File(sorted(glob.glob(os.path.join(steady, "snapshots/*.h5")))[-1], "r") as f:
        g = f["snapshot"]
        fluid = g["phase"][()] == 0
        flux_F = 5e-5 ** 2 * g["velocity"][()][fluid, 0].sum() / 4e-4  # sum m u / (rho0 L)
    nu, F, H = 1e-6, 2e-4, 1e-3
    driven_text = open(case).read().replace("body_force = [2.0e-4, 0.0]", "body_force = [0.0, 0.0]")
    driven_text += ("\n[[phase]]\nname = \"driven\"\nflux = " + repr(flux_F)
                    + "\nflux_relaxation = 0.02\n")
    driven = os.path.join(a.work, "poiseuille_flux.toml")
    open(driven, "w").write(driven_text)
    out_d = os.path.join(a.work, "poiseuille_flux")
    r = run([exe, "run", driven, "--out", out_d, "--set", "run.end_time=1.0",
             "--set", "output.every=0.5", "--set", "output.monitor_every=0.01"])
    check(r.returncode == 0, "the flux-driven channel runs: " + r.stderr.strip()[-160:])
    rows, names = read_monitor(os.path.join(out_d, "poiseuille_monitor.csv"))
    check("fluid_flux_x" in names and "drive_x" in names and "drive_x [m/s^2]" in rows[0],
          "a driven run's monitor carries the flux and the drive, with units")
    late = [row for row in rows[1:] if float(row[0]) >= 0.8]
    drive = np.mean([float(row[names.index("drive_x")]) for row in late])
    flux = np.mean([float(row[names.index("fluid_flux_x")]) for row in late])
    check(abs(flux - flux_F) < 1e-3 * flux_F,
          f"the drive holds the flux: {flux:.6e} against the target {flux_F:.6e} m^2/s")
    check(abs(drive - F) < 1e-3 * F,
          f"the drive settles at the body force that gives this flux: {drive:.5e} against {F}")
    exact = 12 * nu * flux_F / H ** 3
    check(abs(drive - exact) < 0.02 * exact,
          f"and within 2 % of 12 nu Q / H^3 = {exact:.5e} ({100 * (drive / exact - 1):+.2f} %)")
    # the controller's state is in the checkpoint: a driven run resumed mid-way is bit for bit
    # (T = 0.045 s, on the snapshot grid, so that both runs take the same steps)
    direct_d, split_d = os.path.join(a.work, "flux_direct"), os.path.join(a.work, "flux_split")
    r1 = run([exe, "run", driven, "--out", direct_d, "--set", "run.end_time=0.09"])
    r2 = run([exe, "run", driven, "--out", split_d, "--set", "run.end_time=0.045"])
    chk_d = os.path.join(split_d, "poiseuille_checkpoint.h5")
    r3 = run([exe, "run", driven, "--out", split_d, "--set", "run.end_time=0.09",
              "--resume", chk_d])
    check(r1.returncode == 0 and r2.returncode == 0 and r3.returncode == 0,
          "a driven run to 2T, to T, and resumed to 2T")
    with h5py.File(os.path.join(direct_d, "poiseuille_checkpoint.h5"), "r") as fa, \
            h5py.File(chk_d, "r") as fb:
        ga, gb = fa["checkpoint/arrays"], fb["checkpoint/arrays"]
        check(all(np.array_equal(ga[k][()], gb[k][()]) for k in ga)
              and fa["checkpoint"].attrs["real:flux_drive"]
              == fb["checkpoint"].attrs["real:flux_drive"],
              "a driven run resumed from its checkpoint is bit for bit, the drive's state too")
    bad_axis = driven_text.replace("flux_relaxation = 0.02", "flux_relaxation = 0.02\nflux_axis = \"y\"")
    bad = os.path.join(a.work, "flux_bad_axis.toml")
    open(bad, "w").write(bad_axis)
    r = run([exe, "check", bad])
    check(r.returncode == 2 and "phase[0].flux" in r.stderr and "periodic" in r.stderr,
          "a flux along a walled axis is refused, naming the key: " + r.stderr.strip()[:140])

    # phases: the Couette plate rests for 0.03 s, then moves; a second case stops on a rule
    couette = open(os.path.join(a.root, "tools/cases/couette.toml")).read()
    couette = couette.replace('type = "walls"          # the moving top plate',
                              'name = "plate"\ntype = "walls"')
    couette = couette.replace("velocity = [2.5e-5, 0.0]", "velocity = [0.0, 0.0]")
    couette += """
[[phase]]
name = "rest"
duration = 0.03

[[phase]]
name = "shear"
walls = "plate"
wall_velocity = [2.5e-5, 0.0]
stop_when = "max_speed < 1e-9"
"""
    phased = os.path.join(a.work, "phased.toml")
    open(phased, "w").write(couette)
    out3 = os.path.join(a.work, "phased")
    r = run([exe, "run", phased, "--out", out3, "--set", "run.end_time=0.06",
             "--set", "output.monitor_every=0.005"])
    check(r.returncode == 0 and 'phase "shear" starts at t = 0.03' in r.stderr,
          "phases: the second phase starts after the first's duration")
    with open(os.path.join(out3, "couette_monitor.csv")) as f:
        rows = [list(map(float, x)) for x in list(csv.reader(f))[1:]]
    before = [row[3] for row in rows if row[0] <= 0.03 + 1e-12]
    after = [row[3] for row in rows if row[0] > 0.031]
    check(max(before) == 0 and min(after) > 0,
          "the fluid is still while the plate rests and moves once it slides")
    stopper = couette.replace('stop_when = "max_speed < 1e-9"', 'stop_when = "max_speed < 1.0"')
    open(phased, "w").write(stopper)
    r = run([exe, "run", phased, "--out", os.path.join(a.work, "stopped"),
             "--set", "run.end_time=0.5", "--set", "output.monitor_every=0.005"])
    check(r.returncode == 0 and "t = 0.035 s" in r.stdout,
          "a stop rule that holds ends the run at the next monitor sample: " + r.stdout.strip()[:60])
    for key, end, why in (
            ("min_duration = 0.012", "0.045",
             "min_duration holds the stop rule back: the first sample after 0.03 + 0.012 s"),
            ("stop_hold = 0.02", "0.055",
             "stop_hold: the rule holds from the sample at 0.035 s and must hold 0.02 s, so the "
             "sample at 0.055 s")):
        open(phased, "w").write(stopper.replace('stop_when = "max_speed < 1.0"',
                                                'stop_when = "max_speed < 1.0"\n' + key))
        r = run([exe, "run", phased, "--out", os.path.join(a.work, key.split()[0]),
                 "--set", "run.end_time=0.5", "--set", "output.monitor_every=0.005"])
        check(r.returncode == 0 and f"t = {end} s" in r.stdout,
              why + " ends the run: " + r.stdout.strip()[:60])
    r = run([exe, "check", phased, "--set", 'phase.walls="nowhere"'])
    check(r.returncode == 2, "--set cannot reach into [[phase]] entries (exit 2)")

    # a solid case runs the solid model (a clamped plate sagging under gravity)
    plate = os.path.join(a.root, "tools/cases/cantilever_gravity.toml")
    out4 = os.path.join(a.work, "plate")
    r = run([exe, "run", plate, "--out", out4, "--set", "run.end_time=0.02"])
    snaps4 = sorted(glob.glob(os.path.join(out4, "snapshots/*.h5")))
    check(r.returncode == 0 and len(snaps4) == 2, "biosph run cantilever_gravity (t = 0.02)")
    with h5py.File(snaps4[-1], "r") as f:
        g = f["snapshot"]
        phase, v = g["phase"][()], g["velocity"][()]
        check(set(phase) == {1} and g["deviatoric_stress"].shape == (664, 4),
              "664 biofilm particles with their deviatoric stress (xx yy xy zz)")
        check(v[:, 1].mean() < 0, "the plate starts to sag (mean v_y < 0; elastic waves move a few up)")

    # the plots run on the output
    plot = ["/usr/bin/python3", os.path.join(a.root, "tools/plot/biosph_plot.py")]
    png = os.path.join(out, "profile.png")
    r = run(plot + ["channel", snaps[-1], "--nu", "1e-6", "--width", "1e-3", "--force", "2e-4",
                    "-o", png])
    check(r.returncode == 0 and os.path.getsize(png) > 10000, "channel profile PNG written")
    r = run(plot + ["snapshot", snaps[-1], "--field", "velocity", "-o", png])
    check(r.returncode == 0 and os.path.getsize(png) > 10000, "snapshot PNG written")
    r = run(plot + ["snapshot", snaps[-1], "--field", "nonsense", "-o", png])
    check(r.returncode != 0 and "no field 'nonsense'" in r.stderr, "a wrong field is named")

    # an unwritable output directory: exit 1, the path named
    blocker = os.path.join(a.work, "blocker")
    open(blocker, "w").write("a file, not a directory")
    r = run([exe, "run", case, "--out", os.path.join(blocker, "out"), "--set", "run.end_time=0.01"])
    check(r.returncode == 1 and "blocker" in r.stderr, "an unwritable --out exits 1 naming it")

    # SIGINT: stops with 130, the state at the interrupt is written
    out2 = os.path.join(a.work, "interrupted")
    tank = os.path.join(a.root, "tools/cases/hydrostatic_tank.toml")
    p = subprocess.Popen([exe, "run", tank, "--out", out2, "--set", "run.end_time=1000",
                          "--set", "output.every=500"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    p.send_signal(signal.SIGINT)
    stdout, _ = p.communicate(timeout=60)
    snaps2 = sorted(glob.glob(os.path.join(out2, "snapshots/*.h5")))
    check(p.returncode == 130 and "interrupted" in stdout, f"SIGINT exits 130 ({p.returncode})")
    if snaps2:
        with h5py.File(snaps2[-1], "r") as f:
            t = f["snapshot"].attrs["time"]
        check(len(snaps2) == 2 and 0 < t < 1000, f"the state at the interrupt (t = {t:.3g} s) is written")
        check(os.path.exists(os.path.join(out2, "hydrostatic_tank_checkpoint.h5")),
              "SIGINT writes a checkpoint")
    else:
        check(False, "the state at the interrupt is written")

    finish("CLI")


if __name__ == "__main__":
    main()
