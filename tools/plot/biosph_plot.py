#!/usr/bin/python3
"""Plots of biosph output (PNG). Run with Debian's python3 (/usr/bin/python3), which has
matplotlib, h5py and numpy.

    biosph_plot.py snapshot SNAPSHOT.h5 [--field pressure] [--slice-axis z --slice-at 0.1] -o OUT.png
    biosph_plot.py monitor MONITOR.csv [MONITOR.csv ...] [--columns kinetic_energy,max_speed]
                   [--labels 3um,6um] -o OUT.png
    biosph_plot.py hydrostatic SNAPSHOT.h5 --rho 1000 --g 1 --depth 0.9 [--cut-x X] -o OUT.png
    biosph_plot.py flow SNAPSHOT.h5 -o OUT.png
    biosph_plot.py probe PROBE.csv [--column pressure] [--points 0,5] -o OUT.png
    biosph_plot.py channel SNAPSHOT.h5 [SNAPSHOT.h5 ...] --nu 1e-6 --width 1e-3
                   (--force 2e-4 | --top-speed 2.5e-5) -o OUT.png

snapshot: the particles coloured by a field (a vector field by its magnitude); for a 3D run,
the particles within one spacing of a plane. monitor: time series from monitor CSVs, one
panel per column (the tip displacement of a biofilm case: --columns tip_displacement_x) and one
line per file, labelled by its directory unless --labels names them (a resolution study).
hydrostatic: fluid pressure against depth with the analytic rho g (H - y); with --cut-x, a
pressure map and a vertical cut through fluid and biofilm (the paper's Fig. 5).
flow: the biofilm over the fluid's speed and streamlines (the paper's Fig. 6).
probe: a probe CSV's column against time, one line per probe point.
channel: the fluid's u_x against y (layer means) with the Poiseuille or Couette series
solution of VERIFICATION.md at each snapshot's time, and the L2 error in the legend.
"""
import argparse
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FLUID, BIOFILM, WALL = 0, 1, 2


def load(path):
    with h5py.File(path, "r") as f:
        g = f["snapshot"]
        data = {k: g[k][()] for k in g.keys()}
        units = {k: g[k].attrs.get("units", b"") for k in g.keys()}
        units = {k: (v.decode() if isinstance(v, bytes) else str(v)) for k, v in units.items()}
        return data, units, float(g.attrs["time"])


def periodic_extent(path):
    """[(lower, upper)] of the periodic axes of the run a snapshot came from (None for the
    others), read from the case summary biosph stores in the snapshot's `case` attribute;
    [] when the snapshot has none."""
    with h5py.File(path, "r") as f:
        case = f["snapshot"].attrs.get("case", b"")
    case = case.decode() if isinstance(case, bytes) else str(case)
    entries = {}
    for line in case.splitlines():
        key, sep, value = line.partition(" = ")
        if sep and key in ("domain.lower", "domain.upper", "domain.periodic"):
            entries[key] = value.split("]")[0].strip("[ ").split(",")
    if len(entries) < 3:
        return []
    return [(float(lo), float(hi)) if flag.strip() == "true" else None
            for lo, hi, flag in zip(entries["domain.lower"], entries["domain.upper"],
                                    entries["domain.periodic"])]


def snapshot(args):
    data, units, time = load(args.file)
    if args.field not in data:
        sys.exit(f"biosph_plot: {args.file} has no field '{args.field}' "
                 f"(it has: {', '.join(sorted(data))})")
    x = data["position"]
    value = data[args.field].astype(float)
    label = f"{args.field} [{units.get(args.field, '')}]"
    if value.ndim == 2:
        value = np.linalg.norm(value, axis=1)
        label = f"|{args.field}| [{units.get(args.field, '')}]"
    keep = np.ones(len(x), bool)
    if args.slice_axis:
        a = "xyz".index(args.slice_axis)
        keep = np.abs(x[:, a] - args.slice_at) < args.slice_width
    if args.hide_walls and "phase" in data:
        keep &= data["phase"] != WALL
    axes = [i for i in range(3) if "xyz"[i] != (args.slice_axis or "z")][:2]
    span = np.ptp(x[keep][:, axes], axis=0) if keep.any() else np.ones(2)
    aspect = span[1] / span[0] if span[0] > 0 else 1.0
    fig, ax = plt.subplots(figsize=(min(max(4.5 / aspect, 4.0), 10.0) + 2.0, 4.5))
    sc = ax.scatter(x[keep, axes[0]], x[keep, axes[1]], c=value[keep], s=args.size,
                    cmap="viridis", linewidths=0)
    if "phase" in data and not args.hide_walls:
        w = keep & (data["phase"] == WALL)
        ax.scatter(x[w, axes[0]], x[w, axes[1]], c="0.6", s=args.size, linewidths=0,
                   label="wall")
        ax.legend(loc="upper right")
    fig.colorbar(sc, ax=ax, label=label)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{'xyz'[axes[0]]} [m]")
    ax.set_ylabel(f"{'xyz'[axes[1]]} [m]")
    ax.set_title(f"{args.file.split('/')[-1]}: t = {time:.4g} s", fontsize=10, pad=14)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)


def read_monitor(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


def monitor(args):
    """One panel per column, one line per monitor CSV (a resolution study overlays its runs)."""
    runs = [(path, *read_monitor(path)) for path in args.files]
    labels = args.labels.split(",") if args.labels else \
        [os.path.basename(os.path.dirname(os.path.abspath(p))) for p in args.files]
    if len(labels) != len(runs):
        sys.exit(f"biosph_plot: {len(labels)} labels for {len(runs)} monitor files")
    header = runs[0][1]
    names = [h.split(" [")[0] for h in header]
    cols = args.columns.split(",") if args.columns else [n for n in names[3:6]]
    for path, head, _ in runs:
        have = [h.split(" [")[0] for h in head]
        for c in cols:
            if c not in have:
                sys.exit(f"biosph_plot: {path} has no column '{c}' (it has: {', '.join(have)})")
    fig, axs = plt.subplots(len(cols), 1, figsize=(7, 2.4 * len(cols)), sharex=True,
                            squeeze=False)
    for ax, c in zip(axs[:, 0], cols):
        for (path, head, rows), label in zip(runs, labels):
            i = [h.split(" [")[0] for h in head].index(c)
            t, v = rows[:, 0], rows[:, i]
            if c == "kinetic_energy" and np.any(v > 0):  # spans decades: log scale, no zeros
                t, v = t[v > 0], v[v > 0]
                ax.set_yscale("log")
            ax.plot(t, v, label=label if len(runs) > 1 else None)
        ax.set_ylabel(header[names.index(c)])
        ax.grid(alpha=0.3)
    if len(runs) > 1:
        axs[0, 0].legend(fontsize=8)
    axs[-1, 0].set_xlabel(header[0])
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)


def hydrostatic(args):
    data, _, time = load(args.file)
    x, p, phase = data["position"], data["pressure"], data["phase"]
    ref = args.rho * args.g * args.depth
    fluid = phase == FLUID
    if args.cut_x is None:  # every fluid particle against depth
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.plot(p[fluid] / ref, x[fluid, 1], ".", ms=2, alpha=0.5, label="SPH fluid particles")
    else:  # the paper's Fig. 5: a map of p / (rho g H), and a vertical cut through fluid and solid
        fig, (axm, ax) = plt.subplots(1, 2, figsize=(11, 5), gridspec_kw={"width_ratios": [1.6, 1]})
        solid = phase == BIOFILM
        lim = dict(vmin=min(0.0, (p[phase != WALL] / ref).min()), vmax=(p[phase != WALL] / ref).max())
        sc = axm.scatter(x[fluid, 0], x[fluid, 1], c=p[fluid] / ref, s=args.size, cmap="viridis",
                         linewidths=0, **lim)
        axm.scatter(x[solid, 0], x[solid, 1], c=p[solid] / ref, s=args.size, cmap="viridis",
                    marker="s", edgecolors="k", linewidths=0.15, **lim)
        axm.scatter(x[phase == WALL, 0], x[phase == WALL, 1], c="0.6", s=args.size, linewidths=0)
        axm.axvline(args.cut_x, color="r", lw=0.8)
        fig.colorbar(sc, ax=axm, label=r"$p / (\rho_f g H)$")
        axm.set_aspect("equal")
        axm.set_xlabel("x [m]")
        axm.set_ylabel("y [m]")
        axm.set_title("pressure (biofilm: edged squares, red: the cut)", fontsize=10)
        near = np.abs(x[:, 0] - args.cut_x) < args.cut_width
        for sel, name, mark in ((fluid, "fluid", "."), (solid, "biofilm (its P)", "x")):
            sel = sel & near
            if sel.any():
                ax.plot(p[sel] / ref, x[sel, 1], mark, ms=3, label=f"SPH {name}, x = {args.cut_x:.3g}")
    yy = np.linspace(0, args.depth, 50)
    ax.plot(args.rho * args.g * (args.depth - yy) / ref, yy, "k-", lw=1.5,
            label=r"$\rho g (H - y)$")
    ax.set_xlabel(r"$p / (\rho g H)$")
    ax.set_ylabel("y [m]")
    ax.set_title(f"hydrostatic pressure, t = {time:.3g} s")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)


def fluid_velocity_grid(path, data, nx=300):
    """The fluid's velocity on a regular grid (gx, gy, U, V; U and V masked outside the fluid),
    interpolated linearly on a Delaunay triangulation of the fluid particles of snapshot
    `path` (its fields `data`)."""
    import matplotlib.tri as mtri

    x, v = data["position"], data["velocity"]
    fluid = data["phase"] == FLUID
    fx, fy, fv = x[fluid, 0], x[fluid, 1], v[fluid]
    lo, hi = [fx.min(), fy.min()], [fx.max(), fy.max()]
    # A periodic x gets the fluid's images from a strip past each end, so the triangulation
    # spans the whole period and the map reaches the domain's ends (without them the jagged
    # first and last columns of particles leave white slivers there).
    periodic = periodic_extent(path)
    if periodic and periodic[0] is not None:
        start, end = periodic[0]
        length, strip = end - start, 0.05 * (end - start)
        near_start, near_end = fx < start + strip, fx > end - strip
        fy = np.concatenate([fy, fy[near_start], fy[near_end]])
        fv = np.concatenate([fv, fv[near_start], fv[near_end]])
        fx = np.concatenate([fx, fx[near_start] + length, fx[near_end] - length])
        lo[0], hi[0] = start, end
    tri = mtri.Triangulation(fx, fy)
    # drop the long triangles that bridge the biofilm (no fluid inside it)
    t = tri.triangles
    edge = np.max([np.hypot(fx[t[:, i]] - fx[t[:, (i + 1) % 3]], fy[t[:, i]] - fy[t[:, (i + 1) % 3]])
                   for i in range(3)], axis=0)
    tri.set_mask(edge > 2.0 * np.median(edge))
    gx = np.linspace(lo[0], hi[0], nx)
    gy = np.linspace(lo[1], hi[1], max(int(nx * (hi[1] - lo[1]) / (hi[0] - lo[0])), 20))
    GX, GY = np.meshgrid(gx, gy)
    return (gx, gy, mtri.LinearTriInterpolator(tri, fv[:, 0])(GX, GY),
            mtri.LinearTriInterpolator(tri, fv[:, 1])(GX, GY))


def flow(args):
    """The paper's Fig. 6: the biofilm's particles over the fluid's speed and streamlines."""
    data, _, time = load(args.file)
    x, phase = data["position"], data["phase"]
    solid, wall = phase == BIOFILM, phase == WALL
    gx, gy, U, V = fluid_velocity_grid(args.file, data)
    GX, GY = np.meshgrid(gx, gy)
    speed = np.ma.sqrt(U**2 + V**2)
    aspect = np.ptp(gy) / np.ptp(gx)
    fig, ax = plt.subplots(figsize=(11, max(11 * aspect, 3) + 1))
    im = ax.pcolormesh(GX, GY, speed, cmap="Blues", shading="auto")
    ax.streamplot(gx, gy, U.filled(np.nan), V.filled(np.nan), color="0.25", density=args.density,
                  linewidth=0.6, arrowsize=0.6)
    ax.scatter(x[wall, 0], x[wall, 1], c="0.6", s=args.size, linewidths=0)
    ax.scatter(x[solid, 0], x[solid, 1], c="C1", s=args.size, linewidths=0, label="biofilm")
    fig.colorbar(im, ax=ax, label="fluid speed [m/s]")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{args.file.split('/')[-1]}: t = {time:.4g} s, streamlines of the fluid",
                 fontsize=10)
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)


def probe(args):
    with open(args.file) as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], float)
    names = [h.split(" [")[0] for h in header]
    if args.column not in names:
        sys.exit(f"biosph_plot: {args.file} has no column '{args.column}' "
                 f"(it has: {', '.join(names)})")
    col = names.index(args.column)
    points = sorted(set(data[:, 1].astype(int)))
    if args.points:
        points = [int(p) for p in args.points.split(",")]
    fig, ax = plt.subplots(figsize=(7, 4))
    for p in points:
        sel = data[:, 1].astype(int) == p
        coord_cols = [i for i, n in enumerate(names) if n in ("x", "y", "z")]
        coords = ", ".join(f"{data[sel][0, i]:.3g}" for i in coord_cols)
        ax.plot(data[sel, 0], data[sel, col], label=f"point {p} ({coords})")
    ax.set_xlabel(header[0])
    ax.set_ylabel(header[col])
    if len(points) <= 10:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)


def channel_series(y, t, nu, width, force, top_speed):
    """VERIFICATION.md: transient Poiseuille (body force) or Couette (moving top plate)."""
    u = np.zeros_like(y)
    if force:
        u += force / (2 * nu) * y * (width - y)
        for n in range(200):
            k = 2 * n + 1
            u -= (4 * force * width**2 / (nu * np.pi**3 * k**3) * np.sin(k * np.pi * y / width)
                  * np.exp(-k * k * np.pi**2 * nu * t / width**2))
    if top_speed:
        u += top_speed * y / width
        for n in range(1, 400):
            u += (2 * top_speed / (n * np.pi) * (-1) ** n * np.sin(n * np.pi * y / width)
                  * np.exp(-nu * n * n * np.pi**2 * t / width**2))
    return u


def channel(args):
    if not args.force and not args.top_speed:
        sys.exit("biosph_plot: channel needs --force (Poiseuille) or --top-speed (Couette)")
    fig, ax = plt.subplots(figsize=(6, 5))
    yy = np.linspace(0, args.width, 200)
    scale = args.force * args.width**2 / (8 * args.nu) if args.force else args.top_speed
    for k, path in enumerate(args.files):
        data, _, time = load(path)
        fluid = data["phase"] == FLUID
        y, u = data["position"][fluid, 1], data["velocity"][fluid, 0]
        layer = np.clip((y / args.width * args.layers).astype(int), 0, args.layers - 1)
        ym = np.array([y[layer == j].mean() for j in range(args.layers)])
        um = np.array([u[layer == j].mean() for j in range(args.layers)])
        exact = channel_series(ym, time, args.nu, args.width, args.force, args.top_speed)
        l2 = np.sqrt(np.mean((um - exact) ** 2)) / scale
        color = f"C{k}"
        ax.plot(channel_series(yy, time, args.nu, args.width, args.force, args.top_speed), yy,
                "-", color=color, lw=1)
        ax.plot(um, ym, "o", color=color, ms=4,
                label=f"t = {time:.4g} s, L2 = {100 * l2:.2f} %")
    ax.set_xlabel(r"$u_x$ [m/s]")
    ax.set_ylabel("y [m]")
    ax.set_title("channel: SPH layer means (dots), series solution (lines)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("snapshot", help="particles coloured by a field")
    s.add_argument("file")
    s.add_argument("--field", default="pressure")
    s.add_argument("--slice-axis", choices=["x", "y", "z"])
    s.add_argument("--slice-at", type=float, default=0.0)
    s.add_argument("--slice-width", type=float, default=0.01)
    s.add_argument("--hide-walls", action="store_true")
    s.add_argument("--size", type=float, default=4.0)
    s.add_argument("-o", "--output", required=True)
    s.set_defaults(run=snapshot)
    m = sub.add_parser("monitor", help="time series from monitor CSVs, one line per file")
    m.add_argument("files", nargs="+")
    m.add_argument("--columns")
    m.add_argument("--labels", help="comma-separated, one per file (default: its directory)")
    m.add_argument("-o", "--output", required=True)
    m.set_defaults(run=monitor)
    h = sub.add_parser("hydrostatic", help="pressure against depth with rho g (H - y)")
    h.add_argument("file")
    h.add_argument("--rho", type=float, required=True)
    h.add_argument("--g", type=float, required=True)
    h.add_argument("--depth", type=float, required=True)
    h.add_argument("--cut-x", type=float,
                   help="a vertical cut at this x through fluid and biofilm, with a pressure map")
    h.add_argument("--cut-width", type=float, default=1e-6, help="half width of the cut [m]")
    h.add_argument("--size", type=float, default=3.0)
    h.add_argument("-o", "--output", required=True)
    h.set_defaults(run=hydrostatic)
    w = sub.add_parser("flow", help="biofilm and the fluid's streamlines")
    w.add_argument("file")
    w.add_argument("--density", type=float, default=1.5, help="streamline density")
    w.add_argument("--size", type=float, default=3.0)
    w.add_argument("-o", "--output", required=True)
    w.set_defaults(run=flow)
    q = sub.add_parser("probe", help="a probe CSV column against time")
    q.add_argument("file")
    q.add_argument("--column", default="pressure")
    q.add_argument("--points", help="comma-separated point indices (default: all)")
    q.add_argument("-o", "--output", required=True)
    q.set_defaults(run=probe)
    c = sub.add_parser("channel", help="channel profile against the series solution")
    c.add_argument("files", nargs="+")
    c.add_argument("--nu", type=float, required=True)
    c.add_argument("--width", type=float, required=True)
    c.add_argument("--force", type=float, default=0.0)
    c.add_argument("--top-speed", type=float, default=0.0)
    c.add_argument("--layers", type=int, default=20)
    c.add_argument("-o", "--output", required=True)
    c.set_defaults(run=channel)
    args = p.parse_args()
    try:
        args.run(args)
    except (OSError, KeyError) as e:
        sys.exit(f"biosph_plot: {e}")


if __name__ == "__main__":
    main()
