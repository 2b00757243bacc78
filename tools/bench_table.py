#!/usr/bin/python3
"""Runs bench_kernels and prints one table: throughput per kernel, precision and thread count,
scalar and SIMD, with the SIMD/scalar ratio, and the neighbour rebuild against a density pass.

    /usr/bin/python3 tools/bench_table.py --bench build/bench/bench_kernels [--full] [--out DIR]

The short run (default) uses the 1e5-particle lattice; --full adds 1e4 and 1e6 (several
minutes). All ratios come from one run of one process, as the machines are shared and noisy.
The raw Google Benchmark JSON is kept in DIR/bench_kernels.json, the table in DIR/table.txt.
"""
import argparse
import json
import os
import subprocess
import sys


def run(bench, sizes, min_time, out_json):
    sizes_re = "|".join(str(s) for s in sizes)
    filt = f"/3d/({sizes_re})(/|$)"
    cmd = [bench, f"--benchmark_filter={filt}", f"--benchmark_min_time={min_time}",
           "--benchmark_format=console", f"--benchmark_out={out_json}", "--benchmark_out_format=json"]
    print("running:", " ".join(cmd), flush=True)
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL)
    if done.returncode != 0:
        sys.exit(f"bench_table: {bench} failed with exit code {done.returncode}")
    with open(out_json) as f:
        return json.load(f)


def parse(data):
    """-> {(kernel, precision, size, threads, backend): (particles/s, pairs/s, seconds)}"""
    rows, arch = {}, "?"
    for b in data["benchmarks"]:
        parts = b["name"].split("/")
        seconds = b["real_time"] * {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}[b["time_unit"]]
        arch = b.get("label", arch)
        if parts[0] == "rebuild":  # rebuild/<precision>/3d/<N>/threads:<t>/real_time
            key = ("rebuild", parts[1], int(parts[3]), int(parts[4].split(":")[1]), "-")
        else:  # <kernel>/<precision>/<backend>/3d/<N>/threads:<t>/real_time
            key = (parts[0], parts[1], int(parts[4]), int(parts[5].split(":")[1]), parts[2])
        rows[key] = (b["particles_per_second"], b["pairs_per_second"], seconds)
    return rows, arch


def table(rows, arch):
    lines = [f"biosph kernel benchmarks, 3D lattice, h = 1.5 dx, SIMD = {arch}",
             "Mp/s = million particle updates per second; Gpair/s = pairs within 2h per second",
             "",
             f"{'kernel':<18}{'prec':<8}{'N':>9}{'thr':>4}{'scalar Mp/s':>13}{'simd Mp/s':>11}"
             f"{'simd/scalar':>12}{'simd Gpair/s':>14}"]
    kernels = ["density", "continuity", "velocity_gradient", "laplacian"]
    keys = sorted({(k[1], k[2], k[3]) for k in rows if k[0] != "rebuild"},
                  key=lambda t: (t[1], t[0], t[2]))
    for precision, size, threads in keys:
        for kernel in kernels:
            s = rows.get((kernel, precision, size, threads, "scalar"))
            v = rows.get((kernel, precision, size, threads, "simd"))
            if not s or not v:
                continue
            lines.append(f"{kernel:<18}{precision:<8}{size:>9}{threads:>4}{s[0] / 1e6:>13.2f}"
                         f"{v[0] / 1e6:>11.2f}{v[0] / s[0]:>11.1f}x{v[1] / 1e9:>14.3f}")
    lines.append("")
    lines.append(f"{'rebuild (key+sort+permute+CSR)':<32}{'N':>9}{'thr':>4}{'ms':>9}"
                 f"{'/ density simd pass':>21}")
    for (kernel, precision, size, threads, _), r in sorted(rows.items(),
                                                           key=lambda kv: (kv[0][2], kv[0][1], kv[0][3])):
        if kernel != "rebuild":
            continue
        dens = rows.get(("density", precision, size, threads, "simd"))
        ratio = f"{r[2] / dens[2]:.2f}" if dens else "-"
        lines.append(f"{'rebuild ' + precision:<32}{size:>9}{threads:>4}{r[2] * 1e3:>9.2f}{ratio:>21}")
    lines.append("(a ratio below 0.5 meets the foundation target: a rebuild costs less than half a "
                 "density pass at the same thread count)")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", required=True, help="path to the bench_kernels executable")
    ap.add_argument("--full", action="store_true", help="1e4, 1e5 and 1e6 particles")
    ap.add_argument("--out", default="out/bench", help="folder for the JSON and the table")
    ap.add_argument("--min-time", type=float, default=0.1, help="seconds per benchmark")
    args = ap.parse_args()
    if not os.access(args.bench, os.X_OK):
        sys.exit(f"bench_table: no executable at {args.bench} (build first)")
    try:
        os.makedirs(args.out, exist_ok=True)
    except OSError as e:
        sys.exit(f"bench_table: cannot create output folder {args.out}: {e.strerror}")
    sizes = [10000, 100000, 1000000] if args.full else [100000]
    out_json = os.path.join(args.out, "bench_kernels.json")
    rows, arch = parse(run(args.bench, sizes, args.min_time, out_json))
    text = table(rows, arch)
    tmp = os.path.join(args.out, "table.txt.tmp")
    with open(tmp, "w") as f:
        f.write(text + "\n")
    os.replace(tmp, os.path.join(args.out, "table.txt"))
    print(text)


if __name__ == "__main__":
    main()
