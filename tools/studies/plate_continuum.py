#!/usr/bin/python3
"""The continuum answer for the plate under a water column (the FSI issue's verification 1):
the mid-span deflection of a plane-strain elastic plate clamped at both ends under a uniform
load, by finite elements, to set beside the Euler-Bernoulli value q L^4 / (384 D) that the
issue compares with. Euler-Bernoulli leaves out the plate's shear and the clamp's own 2D
stress field; at L / t = 20 they add a few per cent, which an SPH plate converges to and which
the issue's 5 % bound must leave room for (docs/fsi.md). Run with Debian's python3.

    plate_continuum.py [--span 1] [--thickness 0.05] [--youngs 1e9] [--poisson 0.3]
                       [--load 20944] [--elements 100 5] [--loading body|top]

The plate is [0, L] x [-t, 0], both ends held (u = 0 on x = 0 and x = L), the load q [Pa]
either spread over the thickness as a body force (the dry twin) or pressing on the top face
(the water). Biquadratic (9-node) elements on a regular mesh, 3 x 3 Gauss points, one dense
solve (numpy only: the default mesh is 4,400 unknowns, 160 MB; the same elements on 400 x 20,
solved sparse outside this tool, give a deflection 6e-4 of itself larger). Prints the
deflection at mid-span on the top, middle and bottom lines, and each over the Euler-Bernoulli
value. Exits 2 on a bad command line.
"""
import argparse
import sys

import numpy as np


def quadratic(s):
    """1D quadratic shape functions on [-1, 1] with nodes at -1, 0, 1, and their derivatives."""
    return (np.array([s * (s - 1) / 2, 1 - s * s, s * (s + 1) / 2]),
            np.array([s - 0.5, -2 * s, s + 0.5]))


def deflection(span, thickness, youngs, poisson, load, nx, ny, loading):
    """Mid-span deflections (top, middle, bottom) [m], downward positive."""
    lam = youngs * poisson / ((1 + poisson) * (1 - 2 * poisson))
    mu = youngs / (2 * (1 + poisson))
    elasticity = np.array([[lam + 2 * mu, lam, 0], [lam, lam + 2 * mu, 0], [0, 0, mu]])
    columns, rows = 2 * nx + 1, 2 * ny + 1  # nodes along x and y

    def node(i, j):
        return j * columns + i

    gauss = np.array([-np.sqrt(0.6), 0, np.sqrt(0.6)])
    weight = np.array([5, 8, 5]) / 9
    hx, hy = span / nx, thickness / ny
    # Every element is the same on a regular mesh: one stiffness and one body-force vector.
    # Local node k = 3 jj + ii (ii along x); dofs 2k (x) and 2k + 1 (y).
    k_element = np.zeros((18, 18))
    f_body = np.zeros(18)
    for a, wa in zip(gauss, weight):
        for b, wb in zip(gauss, weight):
            nx_, dnx = quadratic(a)
            ny_, dny = quadratic(b)
            shape = np.outer(ny_, nx_).ravel()
            d_dx = np.outer(ny_, dnx).ravel() * 2 / hx
            d_dy = np.outer(dny, nx_).ravel() * 2 / hy
            strain = np.zeros((3, 18))
            strain[0, 0::2] = d_dx
            strain[1, 1::2] = d_dy
            strain[2, 0::2] = d_dy
            strain[2, 1::2] = d_dx
            w = wa * wb * hx * hy / 4
            k_element += w * strain.T @ elasticity @ strain
            f_body[1::2] -= w * shape * load / thickness
    stiffness = np.zeros((2 * columns * rows, 2 * columns * rows))
    force = np.zeros(2 * columns * rows)
    for ex in range(nx):
        for ey in range(ny):
            nodes = [node(2 * ex + ii, 2 * ey + jj) for jj in range(3) for ii in range(3)]
            dofs = np.ravel([[2 * n, 2 * n + 1] for n in nodes])
            stiffness[np.ix_(dofs, dofs)] += k_element
            if loading == "body":
                force[dofs] += f_body
            elif ey == ny - 1:  # the top edge of the top row of elements
                for a, wa in zip(gauss, weight):
                    nx_, _ = quadratic(a)
                    for ii in range(3):
                        force[2 * node(2 * ex + ii, rows - 1) + 1] -= wa * hx / 2 * nx_[ii] * load
    held = np.zeros(force.size, bool)
    for j in range(rows):
        for i in (0, columns - 1):
            held[2 * node(i, j)] = held[2 * node(i, j) + 1] = True
    free = ~held
    u = np.zeros_like(force)
    u[free] = np.linalg.solve(stiffness[np.ix_(free, free)], force[free])
    mid = columns // 2
    return tuple(-u[2 * node(mid, j) + 1] for j in (rows - 1, rows // 2, 0))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--span", type=float, default=1.0, help="L [m]")
    p.add_argument("--thickness", type=float, default=0.05, help="t [m]")
    p.add_argument("--youngs", type=float, default=1e9, help="E [Pa]")
    p.add_argument("--poisson", type=float, default=0.3, help="nu (plane strain)")
    p.add_argument("--load", type=float, default=9.81 * (1000 * 2.0 + 2700 * 0.05),
                   help="q [Pa]; default g (rho_f H_w + rho_s t) of the shipped case")
    p.add_argument("--elements", type=int, nargs=2, default=[100, 5], metavar=("NX", "NY"))
    p.add_argument("--loading", choices=["body", "top"], default="body")
    a = p.parse_args()
    if not (a.span > 0 and a.thickness > 0 and a.youngs > 0 and a.load > 0):
        p.error("span, thickness, Young modulus and load must be > 0")
    if not -1 < a.poisson < 0.5:
        p.error("the Poisson ratio must lie in (-1, 0.5)")
    if min(a.elements) < 1:
        p.error("at least one element along each axis")
    if (2 * a.elements[0] + 1) * (2 * a.elements[1] + 1) > 20000:
        p.error("more than 20,000 nodes: the dense solve would need over 12 GB")
    rigidity = a.youngs * a.thickness**3 / (12 * (1 - a.poisson**2))
    euler_bernoulli = a.load * a.span**4 / (384 * rigidity)
    print(f"plate L = {a.span} m, t = {a.thickness} m, E = {a.youngs:g} Pa, nu = {a.poisson}, "
          f"q = {a.load:g} Pa ({a.loading}), {a.elements[0]} x {a.elements[1]} elements")
    print(f"Euler-Bernoulli q L^4 / (384 D) = {euler_bernoulli * 1e3:.5f} mm")
    for line, w in zip(("top", "middle", "bottom"),
                       deflection(a.span, a.thickness, a.youngs, a.poisson, a.load,
                                  a.elements[0], a.elements[1], a.loading)):
        print(f"mid-span deflection, {line:6s} {w * 1e3:.5f} mm = {w / euler_bernoulli:.5f} "
              f"of Euler-Bernoulli")
    return 0


if __name__ == "__main__":
    sys.exit(main())
