#pragma once
// What every module of a model shares: the domain, the particle spacing and kernel, the body
// forces, and the re-sort skin; with their case keys ([domain], [resolution], [forces]).

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/schema.hpp"

#include <array>
#include <cmath>

namespace biosph::physics {

/// The box every particle stays in, and its periodic axes ([domain]).
struct Domain {
  std::array<double, 3> lower{}, upper{};
  std::array<bool, 3> periodic{};

  static const schema::Table<Domain>& table() {
    using namespace schema;
    static const Table<Domain> t{
        "domain",
        {required(vector("lower", &Domain::lower, "m",
                         "the box every particle must stay in (walls included)")),
         required(vector("upper", &Domain::upper, "m", "its upper corner")),
         flags("periodic", &Domain::periodic, "periodic axes (the box is the period)")}};
    return t;
  }
  double length(int axis) const { return upper[std::size_t(axis)] - lower[std::size_t(axis)]; }
};

/// Particle spacing and kernel ([resolution]).
struct Resolution {
  double dx = 0;                                 ///< particle spacing [m]
  double h_over_dx = kernels::default_h_over_dx; ///< MODEL.md sec. 2
  /// The cubic spline is the paper's; Wendland C2 does not pair up under compression (a
  /// hydrostatic tank with side walls settles only with it at h = 1.5 dx, docs/fluid.md).
  kernels::KernelShape kernel = kernels::KernelShape::cubic_spline;

  static const schema::Table<Resolution>& table() {
    using namespace schema;
    static const Table<Resolution> t{
        "resolution",
        {required(number("dx", &Resolution::dx, positive(), "m", "particle spacing")),
         number("h_over_dx", &Resolution::h_over_dx, between(1, 3), "",
                "smoothing length over spacing (MODEL.md sec. 2)"),
         choice("kernel", &Resolution::kernel, {"cubic_spline", "wendland_c2"},
                "the paper's kernel, or the one that does not pair up under compression "
                "(docs/fluid.md)")}};
    return t;
  }
};

/// Body forces ([forces]).
struct Forces {
  std::array<double, 3> gravity{};    ///< [m/s^2]
  std::array<double, 3> body_force{}; ///< a uniform driving acceleration [m/s^2]
  double ramp_time = 0;               ///< both ramped in over this time [s]
  double damping = 0;                 ///< zeta [1/s] of -zeta v on fluid and biofilm
  /// The sums carry p - rho_f |g| (top - height) and the body force loses the weight that
  /// pressure carries (docs/fsi.md, "The hydrostatic split"); needs gravity and a fluid.
  bool hydrostatic_split = false;

  double gravity_magnitude(int dim) const {
    double g2 = 0;
    for (int a = 0; a < dim; ++a)
      g2 += gravity[std::size_t(a)] * gravity[std::size_t(a)];
    return std::sqrt(g2);
  }

  static const schema::Table<Forces>& table() {
    using namespace schema;
    static const Table<Forces> t{
        "forces",
        {vector("gravity", &Forces::gravity, "m/s^2", "gravity"),
         vector("body_force", &Forces::body_force, "m/s^2",
                "a uniform driving acceleration (Poiseuille)"),
         number("ramp_time", &Forces::ramp_time, at_least(0), "s",
                "both are ramped in over this time (Adami et al. 2012)"),
         number("damping", &Forces::damping, at_least(0), "1/s",
                "zeta of a damping acceleration -zeta v on fluid and biofilm particles (not in "
                "MODEL.md): a dynamic relaxation that settles a case under a steady load faster "
                "and leaves the static state unchanged; momentum is not conserved while "
                "anything moves"),
         flag("hydrostatic_split", &Forces::hydrostatic_split,
              "the SPH sums carry p - p_h(x), p_h = rho_f |g| (top - height) the fluid's "
              "pressure at rest, and the body force becomes g - (rho_f / rho) g_gravity "
              "(docs/fsi.md, \"The hydrostatic split\"): the hydrostatic state is a null load "
              "exactly; output pressures are full. Needs gravity and a fluid. For closed "
              "channels with solids immersed all round; not for a free surface")}};
    return t;
  }
};

/// The spacing, kernel and re-sort skin a model's stages share, in the run's precision.
template <kernels::Real T, int Dim>
struct Discretisation {
  T dx = 0;                                    ///< particle spacing [m]
  T h_over_dx = T(kernels::default_h_over_dx); ///< MODEL.md sec. 2
  kernels::KernelShape kernel_shape = kernels::KernelShape::cubic_spline;
  T skin = 0; ///< re-sort distance [m]

  Discretisation() = default;
  Discretisation(const Resolution& r, double skin_in_dx)
      : dx(T(r.dx))
      , h_over_dx(T(r.h_over_dx))
      , kernel_shape(r.kernel)
      , skin(T(skin_in_dx * r.dx)) {}

  kernels::SmoothingKernel<T, Dim> kernel() const {
    return kernels::SmoothingKernel<T, Dim>::from_spacing(dx, h_over_dx, kernel_shape);
  }
  /// The cell list's search radius: support 2h plus twice the skin.
  T cutoff() const { return kernel().support() + T(2) * skin; }
  /// The cell list's grid over a domain.
  kernels::GridSpec<T, Dim> grid(const Domain& d) const {
    kernels::GridSpec<T, Dim> g;
    for (int a = 0; a < Dim; ++a) {
      g.lower[a] = T(d.lower[std::size_t(a)]);
      g.upper[a] = T(d.upper[std::size_t(a)]);
      g.periodic[a] = d.periodic[std::size_t(a)];
    }
    g.cutoff = cutoff();
    return g;
  }
};

} // namespace biosph::physics
