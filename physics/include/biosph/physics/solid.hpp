#pragma once
// Hypo-elastic biofilm solid (MODEL.md secs. 5, 6):
//   rates (half step), one pair pass over solid and wall neighbours (sec. 7: fluid particles
//   do not enter; walls enter with their rest volume, the continuity with the solid's density):
//     L_a = sum_b V_b (v_b - v_a) (x) grad_a W_ab                          (Eq. 7)
//     drho_a/dt = sum_b m_b v_ab . grad_a W_ab                             (Eq. 12)
//   Jaumann rate (Eqs. 21, 22), D = (L + L^T)/2, Omega = (L - L^T)/2:
//     dS/dt = 2 G (D - tr(D)/k I) + S Omega^T + Omega S
//     k = 3 in 3D and plane strain (which also evolves S_zz = -(2G/3)(D_xx + D_yy)), k = 2 in
//     plane stress (no S_zz); S is the one at the start of the step (sec. 10).
//   equation of state (Eq. 24, gamma = 1, with the reference pressure of sec. 6):
//     P = p_ref + K (rho/rho0 - 1),   c0 = sqrt(K / rho0)
//   artificial stress (Eqs. 33, 34, per-particle rotation): in the principal axes of
//     sigma_a/rho_a^2 (sigma = -P I + S), R'^ii = -e sigma'^ii/rho_a^2 where sigma'^ii > 0,
//     else 0; R_a is R' rotated back.
//   momentum (sec. 5, the erratum's sign), solid-solid pairs:
//     dv_a/dt = sum_b m_b (sigma_a/rho_a^2 + sigma_b/rho_b^2 - Pi_ab I + f_ab^n (R_a + R_b))
//               . grad_a W_ab + g,      f_ab = W_ab / W(dx)
//     Pi_ab = (-alpha c0 mu_ab + beta mu_ab^2) / rho_ab for v_ab . r_ab < 0, else 0 (Eq. 32),
//     mu_ab = h v_ab . r_ab / (r^2 + 0.01 h^2), rho_ab the pair mean.
//   solid-wall pairs (a solid on dummy particles, bonded to them): the wall carries the
//   solid's stress extrapolated as Adami et al. extrapolate the fluid's pressure,
//     sigma_w = sum_b [sigma_b - rho_b (g . (r_w - r_b)) I] W_wb / sum_b W_wb,
//   and enters the momentum sum as a solid neighbour with m_w = rho_a V_w, A_w = sigma_w/rho0^2.
//   Next to a wall the gradient and divergence stay plain (the walls complete the support).
// Particles with flag::prescribed keep their velocity (a clamped root, a driven end).

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/hydrostatic_field.hpp"
#include "biosph/physics/integrator_stages.hpp"
#include "biosph/physics/schema.hpp"
#include "biosph/physics/stage.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace biosph::physics {

namespace fld = physics::field;
using kernels::In;
using kernels::Out;

/// How a 2D solid is closed in z (MODEL.md sec. 6); 3D ignores it.
enum class PlaneModel { plane_strain, plane_stress };

/// Where the solid's kernel sums are taken: the paper's current configuration (updated
/// Lagrangian, with the artificial stress against the tensile instability), or the reference
/// configuration (total Lagrangian, physics/total_lagrangian.hpp). The material law is the same.
enum class SolidFormulation { updated_lagrangian, total_lagrangian };

/// The pressure a solid particle carries at rest (MODEL.md sec. 6, physics/hydrostatic.hpp).
enum class ReferencePressure { hydrostatic, none };

/// Elastic solid material and numerics (SI units): the case file's [solid].
struct SolidParams {
  /// Mechanical reference density rho_s [kg/m^3]; MODEL.md sec. 6: the paper's 30 (a biomass
  /// concentration), example 3.1 needs about the fluid's.
  double rho0 = 30;
  double youngs_modulus = 0;       ///< E [Pa]
  double poisson_ratio = 0.3;      ///< nu; clamped to max_poisson_ratio where K needs it
  double max_poisson_ratio = 0.45; ///< MODEL.md sec. 6 (the paper's own remark)
  PlaneModel plane = PlaneModel::plane_strain;
  double alpha = 1; ///< artificial viscosity, linear (Eq. 32; MODEL.md default)
  double beta = 0;  ///< artificial viscosity, quadratic
  bool artificial_stress = true;
  bool correct_gradient = true; ///< L M^-1 (SolidRates); false: the paper's plain Eq. 7
  /// The corrected divergence also at particles with a fluid neighbour. Only for a solid that
  /// carries no reference pressure: p_ref already holds the fluid's pressure in the solid's
  /// stress, and the corrected divergence would count that traction twice (docs/fsi.md).
  bool correct_at_interface = false;
  double stress_epsilon = 0.3; ///< e of Eq. 33
  int stress_exponent = 4;     ///< n of Eq. 33
  SolidFormulation formulation = SolidFormulation::updated_lagrangian;
  /// alpha of the total-Lagrangian solid's hourglass penalty (Ganzenmueller 2015; 0.1 is
  /// TrixiParticles' default). Unused by the updated-Lagrangian solid.
  double hourglass = 0.1;
  /// The total-Lagrangian solid's own smoothing length over spacing (0: the resolution's). Its
  /// sums run over a list of their own, so they need not share the fluid's h: a shorter one
  /// bends a thin plate closer to the continuum (h = 1.0 dx against 1.2 dx at 8-24 across;
  /// docs/solid.md, "Smoothing length and bending").
  double h_over_dx = 0;
  /// "hydrostatic": with fluid and gravity each solid particle carries the fluid's pressure at
  /// rest at its current depth as p_ref; "none": p_ref = 0.
  ReferencePressure reference_pressure = ReferencePressure::hydrostatic;

  /// (E, nu) from a shear modulus G and nu: E = 2 G (1 + nu).
  static SolidParams from_shear_modulus(double G, double nu, double rho0) {
    SolidParams s;
    s.youngs_modulus = 2 * G * (1 + nu);
    s.poisson_ratio = nu;
    s.rho0 = rho0;
    return s;
  }

  /// Whether the Poisson ratio is limited by max_poisson_ratio: K = E / (3 (1 - 2 nu)) is
  /// infinite at nu = 0.5 in 3D and plane strain; plane stress needs no clamp.
  bool clamps(int dim) const { return dim == 3 || plane == PlaneModel::plane_strain; }
  /// The Poisson ratio the model uses.
  double effective_poisson_ratio(int dim) const {
    return clamps(dim) ? std::min(poisson_ratio, max_poisson_ratio) : poisson_ratio;
  }
  /// Warnings about the material, for the caller to print (empty if none).
  std::vector<std::string> warnings(int dim) const {
    std::vector<std::string> w;
    if (clamps(dim) && poisson_ratio > max_poisson_ratio)
      w.push_back("solid: Poisson ratio " + std::to_string(poisson_ratio) + " clamped to " +
                  std::to_string(max_poisson_ratio) +
                  " (K = E / (3 (1 - 2 nu)) grows without bound as nu -> 0.5; MODEL.md sec. 6)");
    return w;
  }
  /// G, from the Young modulus and the unclamped Poisson ratio (shear needs no clamp).
  double shear_modulus() const { return youngs_modulus / (2 * (1 + poisson_ratio)); }
  /// The bulk modulus of the equation of state: E / (3 (1 - 2 nu)) in 3D and plane strain
  /// (nu clamped), E / (2 (1 - nu)) in plane stress.
  double bulk_modulus(int dim) const {
    const double nu = effective_poisson_ratio(dim);
    if (dim == 2 && plane == PlaneModel::plane_stress)
      return youngs_modulus / (2 * (1 - nu));
    return youngs_modulus / (3 * (1 - 2 * nu));
  }
  /// c0 = sqrt(K / rho0) (Eq. 24), the sound speed of the equation of state and of Pi_ab.
  double sound_speed(int dim) const { return std::sqrt(bulk_modulus(dim) / rho0); }
  /// The compressional wave speed for the time step (sec. 6): sqrt((K + 4G/3)/rho) in 3D and
  /// plane strain, sqrt(E / ((1 - nu^2) rho)) in plane stress.
  double p_wave_speed(int dim) const {
    if (dim == 2 && plane == PlaneModel::plane_stress)
      return std::sqrt(youngs_modulus / ((1 - poisson_ratio * poisson_ratio) * rho0));
    return std::sqrt((bulk_modulus(dim) + 4 * shear_modulus() / 3) / rho0);
  }

  void validate() const {
    auto bad = [](const std::string& what) { throw std::invalid_argument("solid: " + what); };
    if (!(rho0 > 0) || !std::isfinite(rho0))
      bad("density must be > 0, got " + std::to_string(rho0));
    if (!(youngs_modulus > 0) || !std::isfinite(youngs_modulus))
      bad("Young modulus must be > 0, got " + std::to_string(youngs_modulus));
    if (!(poisson_ratio > -1 && poisson_ratio <= 0.5))
      bad("Poisson ratio must lie in (-1, 0.5], got " + std::to_string(poisson_ratio));
    if (!(max_poisson_ratio > 0 && max_poisson_ratio < 0.5))
      bad("maximum Poisson ratio must lie in (0, 0.5), got " + std::to_string(max_poisson_ratio));
    if (!(alpha >= 0) || !(beta >= 0))
      bad("artificial viscosity alpha, beta must be >= 0");
    if (!(stress_epsilon >= 0) || stress_exponent < 1)
      bad("artificial stress needs e >= 0 and n >= 1");
    if (!(hourglass >= 0) || !std::isfinite(hourglass))
      bad("hourglass coefficient must be >= 0, got " + std::to_string(hourglass));
    if (h_over_dx != 0 && !(h_over_dx >= 1 && h_over_dx <= 3))
      bad("own h / dx must be 0 (the resolution's) or lie in [1, 3], got " +
          std::to_string(h_over_dx));
    if (h_over_dx != 0 && formulation != SolidFormulation::total_lagrangian)
      bad("an own smoothing length needs the total-Lagrangian solid: the updated-Lagrangian one "
          "sums over the cell list at the resolution's h");
  }

  /// The case keys of [solid] (docs/case-file.md). poisson_ratio comes before the moduli: the
  /// shear modulus row sets E = 2 G (1 + nu) from the ratio already read.
  static const schema::Table<SolidParams>& table() {
    using namespace schema;
    using S = SolidParams;
    static const Table<S> t{
        "solid",
        {number("density", &S::rho0, positive(), "kg/m^3",
                "the mechanical density rho_s (MODEL.md: the paper's 30; example 3.1 needs "
                "about rho_f)"),
         number("poisson_ratio", &S::poisson_ratio, between(-1, 0.5, true, false), "", "nu"),
         default_doc(number("youngs_modulus", &S::youngs_modulus, at_least(0), "Pa",
                            "E, or give `shear_modulus` (not both); one is required with "
                            "biofilm particles"),
                     "none"),
         default_doc(derived_number<S>(
                         "shear_modulus",
                         [](S& p, double G) { p.youngs_modulus = 2 * G * (1 + p.poisson_ratio); },
                         [](const S& p) { return p.shear_modulus(); }, at_least(0), "Pa",
                         "G; then E = 2 G (1 + nu)"),
                     "from E"),
         number("max_poisson_ratio", &S::max_poisson_ratio, between(0, 0.5, true, true), "",
                "nu is clamped to this in K for 3D and plane strain, with a warning"),
         choice("plane", &S::plane, {"plane_strain", "plane_stress"},
                "2D closure (MODEL.md sec. 6)"),
         number("alpha", &S::alpha, at_least(0), "",
                "Monaghan artificial viscosity, linear (Eq. 32)"),
         number("beta", &S::beta, at_least(0), "", "Monaghan artificial viscosity, quadratic"),
         flag("artificial_stress", &S::artificial_stress, "Eqs. 33, 34"),
         number("stress_epsilon", &S::stress_epsilon, at_least(0), "", "e of Eq. 33"),
         integer("stress_exponent", &S::stress_exponent, between(1, 12), "", "n of Eq. 33"),
         flag("correct_gradient", &S::correct_gradient,
              "the corrected velocity gradient and stress divergence (docs/solid.md); false: the "
              "paper's plain forms. With fluid in the case the divergence stays plain at "
              "particles with a fluid neighbour unless `interface_divergence = \"corrected\"` "
              "(docs/fsi.md). The total-Lagrangian solid always corrects F and L; false leaves "
              "C0 out of its divergence"),
         choice("formulation", &S::formulation, {"updated_lagrangian", "total_lagrangian"},
                "where the solid's kernel sums are taken: the paper's current configuration "
                "(with the artificial stress), or the configuration the particles were made in "
                "(no artificial stress; docs/solid.md, \"Total-Lagrangian solid\")"),
         number("hourglass", &S::hourglass, at_least(0), "",
                "alpha of the total-Lagrangian solid's hourglass penalty (Ganzenmueller 2015)"),
         default_doc(zero_means(number("h_over_dx", &S::h_over_dx, at_least(0), "",
                                       "the total-Lagrangian solid's own smoothing length over "
                                       "spacing, in [1, 3], for its sums and its step (refused "
                                       "with the updated-Lagrangian solid, whose sums walk the "
                                       "cell list); 0: the resolution's. A shorter h bends a "
                                       "thin plate closer to the continuum (docs/solid.md)"),
                                "the resolution's"),
                     "the resolution's"),
         choice("reference_pressure", &S::reference_pressure, {"hydrostatic", "none"},
                "with fluid and gravity: each biofilm particle's p_ref is the fluid's hydrostatic "
                "pressure at its current depth (re-evaluated every step as the particle moves), "
                "ramped in with gravity (MODEL.md sec. 6)"),
         choice("interface_divergence", &S::correct_at_interface, {"plain", "corrected"},
                "the stress divergence at biofilm particles with a fluid neighbour: the plain "
                "SPH sum (a pre-stressed block needs it), or the corrected one there too, for a "
                "solid without reference pressure (docs/fsi.md, \"The wet rows\")")}};
    return t;
  }
};

/// The determinant of a Dim x Dim row-major matrix (by cofactors of the first row).
template <class T, int Dim>
T determinant_small(const T* m) {
  if constexpr (Dim == 2)
    return m[0] * m[3] - m[1] * m[2];
  else
    return m[0] * (m[4] * m[8] - m[5] * m[7]) + m[1] * (m[5] * m[6] - m[3] * m[8]) +
           m[2] * (m[3] * m[7] - m[4] * m[6]);
}

/// The inverse of a Dim x Dim row-major matrix of order-one entries (a moment matrix, a
/// deformation gradient); false (inv untouched) where |det| <= 1e-3: a near-isolated particle.
template <class T, int Dim>
bool invert_small(const T* m, std::array<T, Dim * Dim>& inv) {
  const T det = determinant_small<T, Dim>(m);
  if (!(std::abs(det) > T(1e-3))) // M = I on a full lattice
    return false;
  if constexpr (Dim == 2) {
    inv = {m[3] / det, -m[1] / det, -m[2] / det, m[0] / det};
  } else {
    const T c00 = m[4] * m[8] - m[5] * m[7], c01 = m[5] * m[6] - m[3] * m[8],
            c02 = m[3] * m[7] - m[4] * m[6];
    inv = {c00 / det, (m[2] * m[7] - m[1] * m[8]) / det, (m[1] * m[5] - m[2] * m[4]) / det,
           c01 / det, (m[0] * m[8] - m[2] * m[6]) / det, (m[2] * m[3] - m[0] * m[5]) / det,
           c02 / det, (m[1] * m[6] - m[0] * m[7]) / det, (m[0] * m[4] - m[1] * m[3]) / det};
  }
  return true;
}

// --- Rates at the half step ----------------------------------------------------------------------

/// L_a (Eq. 7) and drho_a/dt (Eq. 12) of solid particles in one pair pass. Solid neighbours
/// enter with their own mass and density; wall neighbours (a solid bonded to a wall) enter with
/// their rest volume V_w, and the continuity with the solid's density, m_w -> rho_a V_w.
/// With `correct_gradient`, away from walls, L_a is multiplied by the inverse of the moment matrix
/// M_a = sum_b V_b (x_b - x_a) (x) grad_a W_ab (Bonet & Lok 1999; Randles & Libersky 1996),
/// which makes it exact for a linear velocity field also where the support is cut by a free
/// surface: without it a surface particle sees about half its strain rate, and a thin plate
/// in bending is too soft at first order in dx (docs/solid.md, the cantilever).
template <kernels::Real T, int Dim>
struct SolidRates {
  // L (raw), drho/dt solid, M, drho/dt walls, wall weight
  static constexpr int terms = 2 * Dim * Dim + 3;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::gradient;
  static constexpr bool skip_empty_batches = true;
  std::array<const T*, Dim> velocity;
  const T* mass;
  const T* density;
  const std::uint8_t* phase;
  std::array<T*, Dim * Dim> gradient;
  std::array<T*, Dim * Dim> correction; ///< C = M^-1 (identity without the correction)
  T* density_rate;
  T wall_rest_density; ///< the density wall masses were made with: V_w = m_w / this
  bool correct_gradient = true;

  bool wants(std::size_t a) const { return phase[a] == std::uint8_t(kernels::Phase::biofilm); }
  template <class V>
  struct Side {
    V m, rho, solid, wall;
    std::array<V, Dim> v;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Side<V> s;
    s.m = ld(mass, k);
    s.rho = ld(density, k);
    const V ph = ld(phase, k);
    s.solid = phase_weight(ph, kernels::Phase::biofilm);
    s.wall = phase_weight(ph, kernels::Phase::wall);
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(velocity[d], k);
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V vol = b.m / b.rho;
    const V wall_vol = b.wall * b.m / V(wall_rest_density);
    // L sums solid and wall neighbours (the solid is bonded to a wall, which moves with its own
    // velocity); M sums the solid only.
    const V vf = (b.solid * vol + wall_vol) * p.f;
    const V vf_solid = b.solid * vol * p.f;
    std::array<V, terms> c;
    V v_dot_r = V(T(0));
    for (int i = 0; i < Dim; ++i) {
      const V dv = b.v[i] - a.v[i];
      v_dot_r = v_dot_r - dv * p.r[i]; // v_ab . r_ab
      for (int j = 0; j < Dim; ++j) {
        c[i * Dim + j] = vf * dv * p.r[j];
        c[Dim * Dim + 1 + i * Dim + j] =
            V(T(0)) - vf_solid * p.r[i] * p.r[j]; // (x_b - x_a)_i F r_j
      }
    }
    c[Dim * Dim] = b.solid * b.m * p.f * v_dot_r;
    c[2 * Dim * Dim + 1] = wall_vol * a.rho * p.f * v_dot_r;
    c[2 * Dim * Dim + 2] = V(T(0)) - wall_vol * p.f * p.r2; // > 0 iff a wall is in the support
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    std::array<T, Dim * Dim> identity{};
    for (int i = 0; i < Dim; ++i)
      identity[i * Dim + i] = T(1);
    // L M^-1 away from walls: exact for a linear velocity field where a free surface cuts the
    // support. Next to a wall the walls complete the support, as Adami's dummy particles do for
    // the fluid, and carry the solid's extrapolated stress (SolidWallStress): there L and the
    // divergence stay plain (C = I). The correction next to walls was tried and is unstable:
    // a block resting on a wall blows up after 0.6 s (docs/solid.md).
    auto inv = identity;
    const bool near_wall = s[2 * Dim * Dim + 2] > T(0);
    if (correct_gradient && !near_wall)
      invert_small<T, Dim>(s.data() + Dim * Dim + 1, inv);
    for (int i = 0; i < Dim; ++i)
      for (int j = 0; j < Dim; ++j) {
        T l = 0;
        for (int k = 0; k < Dim; ++k)
          l += s[i * Dim + k] * inv[k * Dim + j];
        gradient[i * Dim + j][a] = l;
        correction[i * Dim + j][a] = inv[i * Dim + j];
      }
    // The plain Eq. 12 sum, also with the correction: -rho tr(L M^-1) was tried and makes the
    // cantilever softer (period +15.1 % instead of +13.1 % at 8 across, docs/solid.md).
    density_rate[a] = s[Dim * Dim] + s[2 * Dim * Dim + 1];
  }
};

/// The Jaumann stress rate (Eqs. 21, 22) of solid particles from L and S.
template <kernels::Real T, int Dim>
struct JaumannStressRate {
  using view_type = kernels::View<T, Dim, In<fld::VelocityGradient>, In<fld::Stress>,
                                  In<fld::PhaseTag>, Out<fld::StressRate>>;
  static constexpr const char* name = "stress_rate";
  static constexpr Granularity granularity = Granularity::particles;
  double shear_modulus = 0;
  PlaneModel plane = PlaneModel::plane_strain;

  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    const T two_g = T(2 * shear_modulus);
    const bool plane_stress = Dim == 2 && plane == PlaneModel::plane_stress;
    const T k_inv = plane_stress ? T(0.5) : T(1) / T(3);
    for (std::size_t a = first; a < last; ++a) {
      if (phase[a] != std::uint8_t(kernels::Phase::biofilm))
        continue;
      T L[Dim][Dim], S[Dim][Dim];
      for (int i = 0; i < Dim; ++i)
        for (int j = 0; j < Dim; ++j) {
          L[i][j] = v.template get<fld::VelocityGradient>(i * Dim + j)[a];
          S[i][j] = v.template get<fld::Stress>(fld::symmetric_index(i, j, Dim))[a];
        }
      T trace = 0;
      for (int i = 0; i < Dim; ++i)
        trace += L[i][i];
      for (int i = 0; i < Dim; ++i)
        for (int j = i; j < Dim; ++j) {
          const T d = T(0.5) * (L[i][j] + L[j][i]) - (i == j ? trace * k_inv : T(0));
          // (S Omega^T + Omega S)_ij = sum_k Omega_ik S_kj - S_ik Omega_kj  (Omega^T = -Omega)
          T spin = 0;
          for (int k = 0; k < Dim; ++k) {
            const T omega_ik = T(0.5) * (L[i][k] - L[k][i]);
            const T omega_kj = T(0.5) * (L[k][j] - L[j][k]);
            spin += omega_ik * S[k][j] - S[i][k] * omega_kj;
          }
          v.template get<fld::StressRate>(fld::symmetric_index(i, j, Dim))[a] = two_g * d + spin;
        }
      if constexpr (Dim == 2)
        v.template get<fld::StressRate>(3)[a] = plane_stress ? T(0) : two_g * (-trace / T(3));
    }
  }
};

// --- State at the full step ----------------------------------------------------------------------

/// P = f(t) p_ref + K (rho/rho0 - 1) for solid particles (Eq. 24 with sec. 6's reference
/// pressure). p_ref is the hydrostatic load of the surrounding fluid, so it grows with the
/// body force's ramp f(t) as the fluid's own pressure does (f = 1 without a ramp).
/// Under the hydrostatic split P is stored less f(t) p_h(x) (hydrostatic_field.hpp): with p_ref
/// at the current depth the two cancel and P' = K (rho/rho0 - 1).
template <kernels::Real T, int Dim>
struct SolidEquationOfState {
  using view_type =
      kernels::View<T, Dim, In<fld::Position>, In<fld::Density>, In<fld::ReferencePressure>,
                    In<fld::PhaseTag>, Out<fld::Pressure>>;
  static constexpr const char* name = "solid_equation_of_state";
  static constexpr Granularity granularity = Granularity::particles;
  double bulk_modulus = 0;
  double rho0 = 0;
  BodyForce<T, Dim> body_force; ///< the run's: its ramp f(t) and the split's p_h
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    const auto [first, last] = particle_range(cells, block);
    const double t = info.time + info.dt;
    const auto reference = body_force.reference(t);
    const T f = T(body_force.ramp(t));
    const auto x = v.template get_all<fld::Position>();
    const T* rho = v.template get<fld::Density>();
    const T* p_ref = v.template get<fld::ReferencePressure>();
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    T* p = v.template get<fld::Pressure>();
    const T k = T(bulk_modulus), inv_rho0 = T(1 / rho0);
    for (std::size_t i = first; i < last; ++i)
      if (phase[i] == std::uint8_t(kernels::Phase::biofilm)) {
        p[i] = (f * p_ref[i] - T(reference.at(position_of(x, i)))) + k * (rho[i] * inv_rho0 - T(1));
      }
  }
};

/// The in-plane Cauchy stress sigma = S - P I of particle a.
template <kernels::Real T, int Dim, class ViewT>
void cauchy_stress(const ViewT& v, std::size_t a, T (&sigma)[Dim][Dim]) {
  const T p = v.template get<fld::Pressure>()[a];
  for (int i = 0; i < Dim; ++i)
    for (int j = 0; j < Dim; ++j)
      sigma[i][j] =
          v.template get<fld::Stress>(fld::symmetric_index(i, j, Dim))[a] - (i == j ? p : T(0));
}

/// The stress term of particle a, A = scale * m C^T, with C = GradientCorrection, or C = I
/// where `correct` is false.
template <kernels::Real T, int Dim, class ViewT>
void store_stress_term(const ViewT& v, std::size_t a, const T (&m)[Dim][Dim], bool correct,
                       T scale) {
  for (int i = 0; i < Dim; ++i)
    for (int l = 0; l < Dim; ++l) {
      T sum = 0;
      for (int j = 0; j < Dim; ++j)
        sum += m[i][j] *
               (correct ? v.template get<fld::GradientCorrection>(l * Dim + j)[a] : T(l == j));
      v.template get<fld::StressTerm>(i * Dim + l)[a] = sum * scale;
    }
}

/// A_a = sigma_a C_a^T / rho_a^2 for solid particles, sigma = -P I + S (in plane), C = M^-1 from
/// the rate pass: the momentum pass then sums (A_a + A_b) . grad W, i.e. the stress divergence
/// with the corrected kernel gradient C grad W (Bonet & Lok 1999). The pair force stays
/// antisymmetric, so linear momentum is still conserved; at a free surface the divergence of a
/// linear stress field is no longer cut by half (docs/solid.md, the cantilever). Without the
/// correction (`corrected` false) C = I and A = sigma / rho^2, the paper's form. A particle at
/// a fluid interface (flag::fluid_interface) keeps that form too, unless `correct_at_interface`:
/// there the fluid's interface force carries the surface traction, and a reference pressure in
/// the solid's stress carries it already, which the corrected divergence would count a second
/// time (docs/fsi.md).
template <kernels::Real T, int Dim>
struct SolidStressTerm {
  using view_type = kernels::View<T, Dim, In<fld::Density>, In<fld::Pressure>, In<fld::Stress>,
                                  In<fld::GradientCorrection>, In<fld::PhaseTag>, In<fld::Flags>,
                                  Out<fld::StressTerm>>;
  static constexpr const char* name = "solid_stress_term";
  static constexpr Granularity granularity = Granularity::particles;
  bool corrected = true;
  bool correct_at_interface = false;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const T* rho = v.template get<fld::Density>();
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    const std::uint8_t* flags = v.template get<fld::Flags>();
    for (std::size_t a = first; a < last; ++a) {
      if (phase[a] != std::uint8_t(kernels::Phase::biofilm))
        continue;
      const bool correct =
          corrected && (correct_at_interface || !(flags[a] & kernels::flag::fluid_interface));
      T sigma[Dim][Dim];
      cauchy_stress(v, a, sigma);
      store_stress_term(v, a, sigma, correct, T(1) / (rho[a] * rho[a]));
    }
  }
};

/// The stress a wall particle carries towards the solid (a solid resting on dummy particles):
/// Adami et al.'s wall pressure (MODEL.md sec. 4, Eq. 27) generalised to the stress tensor,
///   sigma_w = sum_b [sigma_b - rho_b (g . (r_w - r_b)) I] W_wb / sum_b W_wb
/// over the solid neighbours b, stored as its stress term A_w = sigma_w / rho0^2 (C_w = I), so
/// that the solid's momentum sums walls as it sums solid neighbours. Walls with no solid
/// neighbour get A_w = 0. The wall is bonded: it passes tension and shear as well as pressure.
/// The hydrostatic term takes g only: a moving wall's own acceleration (Adami's a_w) is left
/// out, as no case moves a wall under a solid. Under the hydrostatic split sigma_b is stored
/// plus p_h(x_b) I, and sigma_w is too: the term becomes (rho_b g - rho_h g_h) . r_wb, as
///   p_h(x_w) - p_h(x_b) = rho_h g_h . r_wb   (hydrostatic_field.hpp).
template <kernels::Real T, int Dim>
struct SolidWallStress {
  static constexpr int in_plane = Dim == 3 ? 6 : 3;
  // sum W, sum W sigma_b, sum W (rho_b g - rho_h g_h) . r_wb
  static constexpr int terms = 2 + in_plane;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::value;
  static constexpr bool skip_empty_batches = true;
  const T* density;
  const T* pressure;
  std::array<const T*, in_plane> stress;
  const std::uint8_t* phase;
  std::array<T*, Dim * Dim> stress_term;
  std::array<T, Dim> g;
  T inv_rho0_sq;
  std::array<T, Dim> split_weight{}; ///< rho_h g_h of the hydrostatic split (zero without)

  bool wants(std::size_t a) const { return phase[a] == std::uint8_t(kernels::Phase::wall); }
  template <class V>
  struct Side {
    V rho, p, solid;
    std::array<V, in_plane> s;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Side<V> side;
    side.rho = ld(density, k);
    side.p = ld(pressure, k);
    side.solid = phase_weight(ld(phase, k), kernels::Phase::biofilm);
    for (int c = 0; c < in_plane; ++c)
      side.s[c] = ld(stress[c], k);
    return side;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>&,
                                  const Side<V>& b) const {
    const V w = b.solid * p.w;
    std::array<V, terms> c;
    c[0] = w;
    for (int k = 0; k < in_plane; ++k)
      c[1 + k] = w * (b.s[k] - (k < Dim ? b.p : V(T(0))));
    V weight_dot_r = V(T(0)); // (rho_b g - rho_h g_h) . r_wb, r_wb = r_w - r_b
    for (int d = 0; d < Dim; ++d)
      weight_dot_r = weight_dot_r + (b.rho * V(g[d]) - V(split_weight[d])) * p.r[d];
    c[1 + in_plane] = w * weight_dot_r;
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    const bool near_solid = s[0] > T(0);
    const T g_dot = s[1 + in_plane];
    for (int i = 0; i < Dim; ++i)
      for (int j = 0; j < Dim; ++j) {
        const T sigma =
            near_solid ? (s[1 + fld::symmetric_index(i, j, Dim)] - (i == j ? g_dot : T(0))) / s[0]
                       : T(0);
        stress_term[i * Dim + j][a] = sigma * inv_rho0_sq;
      }
  }
};

/// R_a of Eq. 33 for one particle from its in-plane sigma/rho^2 (symmetric_index storage):
/// principal axes by Eigen's closed-form solver, R' = -e max(sigma', 0), rotated back.
template <kernels::Real T, int Dim>
std::array<T, Dim == 3 ? 6 : 3> artificial_stress_of(const std::array<T, Dim == 3 ? 6 : 3>& s,
                                                     T epsilon);

/// The artificial stress R (Eqs. 33, 34) of solid particles, from P, S and rho at n+1.
template <kernels::Real T, int Dim>
struct ArtificialStressStage {
  using view_type = kernels::View<T, Dim, In<fld::Density>, In<fld::Pressure>, In<fld::Stress>,
                                  In<fld::PhaseTag>, Out<fld::ArtificialStress>>;
  static constexpr const char* name = "artificial_stress";
  static constexpr Granularity granularity = Granularity::particles;
  double epsilon = 0.3;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    constexpr int n = Dim == 3 ? 6 : 3; // in-plane components
    const auto [first, last] = particle_range(cells, block);
    const T* rho = v.template get<fld::Density>();
    const T* p = v.template get<fld::Pressure>();
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    for (std::size_t a = first; a < last; ++a) {
      if (phase[a] != std::uint8_t(kernels::Phase::biofilm))
        continue;
      const T inv2 = T(1) / (rho[a] * rho[a]);
      std::array<T, n> sigma;
      for (int c = 0; c < n; ++c)
        sigma[c] = (v.template get<fld::Stress>(c)[a] - (c < Dim ? p[a] : T(0))) * inv2;
      const auto r = artificial_stress_of<T, Dim>(sigma, T(epsilon));
      for (int c = 0; c < n; ++c)
        v.template get<fld::ArtificialStress>(c)[a] = r[c];
    }
  }
};

// --- Momentum at the full step -------------------------------------------------------------------

/// Stress, artificial viscosity and artificial stress accelerations of solid particles, over
/// solid neighbours and over wall neighbours carrying the solid's extrapolated stress.
template <kernels::Real T, int Dim>
struct SolidMomentum {
  static constexpr int terms = Dim;
  static constexpr int in_plane = Dim == 3 ? 6 : 3;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::both;
  static constexpr bool skip_empty_batches = true;
  const T* mass;
  const T* density;
  std::array<const T*, Dim> velocity;
  std::array<const T*, Dim * Dim> stress_term; ///< A = sigma C^T / rho^2; walls: sigma_w / rho0^2
  std::array<const T*, in_plane> artificial;
  const std::uint8_t* phase;
  std::array<T*, Dim> acceleration;
  T h, eps;        ///< smoothing length, 0.01 h^2
  T alpha_c, beta; ///< alpha c0, beta of Eq. 32
  T inv_w_dx;      ///< 1 / W(dx)
  int exponent;    ///< n of Eq. 33
  bool use_artificial_stress;
  T wall_rest_density; ///< V_w = m_w / this

  bool wants(std::size_t a) const { return phase[a] == std::uint8_t(kernels::Phase::biofilm); }
  template <class V>
  struct Side {
    V m, rho, solid, wall;
    std::array<V, Dim> v;
    std::array<V, Dim * Dim> A;
    std::array<V, in_plane> r;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Side<V> s;
    s.m = ld(mass, k);
    s.rho = ld(density, k);
    const V ph = ld(phase, k);
    s.solid = phase_weight(ph, kernels::Phase::biofilm);
    s.wall = phase_weight(ph, kernels::Phase::wall);
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(velocity[d], k);
    for (int c = 0; c < Dim * Dim; ++c)
      s.A[c] = ld(stress_term[c], k);
    for (int c = 0; c < in_plane; ++c)
      s.r[c] = use_artificial_stress ? ld(artificial[c], k) : V(T(0));
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V zero(T(0));
    // artificial viscosity (Eq. 32), approaching pairs only
    V v_dot_r = zero;
    for (int d = 0; d < Dim; ++d)
      v_dot_r = v_dot_r + (a.v[d] - b.v[d]) * p.r[d];
    const V mu = V(h) * v_dot_r / (p.r2 + V(eps));
    const V rho_mean = V(T(0.5)) * (a.rho + b.rho);
    const V pi = kernels::select(v_dot_r < zero, (V(beta) * mu - V(alpha_c)) * mu / rho_mean, zero);
    // artificial stress factor f^n, f = W / W(dx)
    V fn = zero;
    if (use_artificial_stress) {
      const V f = p.w * V(inv_w_dx);
      fn = f;
      for (int k = 1; k < exponent; ++k)
        fn = fn * f;
    }
    const V iso = b.solid * b.m * pi;
    // m_b ((A_a + A_b) + f^n (R_a + R_b)) . grad W, A = sigma C^T / rho^2; a wall enters with
    // m_w = rho_a V_w and its extrapolated A_w (SolidWallStress), R_w = 0
    const V scale = (b.solid * b.m + b.wall * a.rho * b.m / V(wall_rest_density)) * p.f;
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i) {
      V t = zero;
      for (int j = 0; j < Dim; ++j)
        t = t +
            (a.A[i * Dim + j] + b.A[i * Dim + j] +
             fn * (a.r[fld::symmetric_index(i, j, Dim)] + b.r[fld::symmetric_index(i, j, Dim)])) *
                p.r[j];
      c[i] = scale * t - iso * p.f * p.r[i];
    }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    for (int d = 0; d < Dim; ++d)
      acceleration[d][a] += s[d];
  }
};

/// a = 0 for particles with flag::prescribed: their velocity stays what it was set to. With
/// Target = InterfaceAcceleration, the same for the fluid's force on a sub-cycled solid.
template <kernels::Real T, int Dim, class Target = fld::Acceleration>
struct PrescribedMotion {
  using view_type = kernels::View<T, Dim, In<fld::Flags>, Out<Target>>;
  static constexpr const char* name = "prescribed_motion";
  static constexpr Granularity granularity = Granularity::particles;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const std::uint8_t* flags = v.template get<fld::Flags>();
    for (int d = 0; d < Dim; ++d) {
      T* a = v.template get<Target>(d);
      for (std::size_t i = first; i < last; ++i)
        if (flags[i] & kernels::flag::prescribed)
          a[i] = 0;
    }
  }
};

// --- Compiled passes and their stages ------------------------------------------------------------

template <kernels::Real T, int Dim>
using SolidRatesView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>, In<fld::Density>,
                  In<fld::PhaseTag>, Out<fld::VelocityGradient>, Out<fld::GradientCorrection>,
                  Out<fld::DensityRate>>;
template <kernels::Real T, int Dim>
using SolidMomentumView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>, In<fld::Density>,
                  In<fld::StressTerm>, In<fld::ArtificialStress>, In<fld::PhaseTag>,
                  Out<fld::Acceleration>>;
template <kernels::Real T, int Dim>
using SolidWallStressView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Density>, In<fld::Pressure>, In<fld::Stress>,
                  In<fld::PhaseTag>, Out<fld::StressTerm>>;

/// L and drho/dt of the solid particles of `block`.
template <kernels::Real T, int Dim>
void solid_rates(const kernels::CellList<T, Dim>& cells,
                 const kernels::SmoothingKernel<T, Dim>& kernel, const SolidRatesView<T, Dim>& view,
                 double wall_rest_density, bool correct_gradient, kernels::Backend backend,
                 CellBlock block);

/// Adds the solid accelerations to the solid particles of `block`.
template <kernels::Real T, int Dim>
void solid_momentum(const kernels::CellList<T, Dim>& cells,
                    const kernels::SmoothingKernel<T, Dim>& kernel,
                    const SolidMomentumView<T, Dim>& view, const SolidParams& solid, T dx,
                    double wall_rest_density, kernels::Backend backend, CellBlock block);

/// The stress term A_w of the wall particles of `block` (SolidWallStress).
template <kernels::Real T, int Dim>
void solid_wall_stress(const kernels::CellList<T, Dim>& cells,
                       const kernels::SmoothingKernel<T, Dim>& kernel,
                       const SolidWallStressView<T, Dim>& view, double rho0,
                       const std::type_identity_t<std::array<T, Dim>>& g,
                       const PressureReference<Dim>& reference, kernels::Backend backend,
                       CellBlock block);

template <kernels::Real T, int Dim>
struct SolidRatesStage {
  using view_type = SolidRatesView<T, Dim>;
  static constexpr const char* name = "solid_rates";
  kernels::SmoothingKernel<T, Dim> kernel;
  double wall_rest_density = 1000;
  bool correct_gradient = true;
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    solid_rates(cells, kernel, v, wall_rest_density, correct_gradient, backend, block);
  }
};

template <kernels::Real T, int Dim>
struct SolidMomentumStage {
  using view_type = SolidMomentumView<T, Dim>;
  static constexpr const char* name = "solid_momentum";
  kernels::SmoothingKernel<T, Dim> kernel;
  SolidParams solid;
  T dx = 0;
  double wall_rest_density = 1000;
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    solid_momentum(cells, kernel, v, solid, dx, wall_rest_density, backend, block);
  }
};

template <kernels::Real T, int Dim>
struct SolidWallStressStage {
  using view_type = SolidWallStressView<T, Dim>;
  static constexpr const char* name = "solid_wall_stress";
  kernels::SmoothingKernel<T, Dim> kernel;
  double rho0 = 1000;           ///< the solid's rest density: A_w = sigma_w / rho0^2
  BodyForce<T, Dim> body_force; ///< the run's: g(t) for the hydrostatic term, the split's p_h
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    const double t = info.time + info.dt;
    solid_wall_stress(cells, kernel, v, rho0, body_force.at(info, kernels::Phase::biofilm),
                      body_force.reference(t), backend, block);
  }
};

} // namespace biosph::physics
