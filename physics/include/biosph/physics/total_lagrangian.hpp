#pragma once
// The solid's total-Lagrangian discretisation (solid.formulation = "total_lagrangian";
// docs/solid.md, "Total-Lagrangian solid"). The material law is the paper's hypo-elastic one
// (MODEL.md secs. 5, 6: the Jaumann rate of Eqs. 21, 22, the equation of state Eq. 24); only the
// kernel sums move to the reference configuration X, where every particle was made
// (ParticleSet::write), as O'Connor & Rogers (2021) do for the plate of issue 7's first check:
//   W0_ab = W(|X_ab|), grad0 W_ab = F0(|X_ab|) X_ab, X_ab = X_a - X_b (nearest periodic image),
//   V0_b = m_b / rho_s0, over solid neighbours b only (no walls, no fluid: anchored particles
//   clamp a total-Lagrangian solid).
//   correction  C0_a = M0_a^-1,  M0_a = sum_b V0_b (X_b - X_a) (x) grad0 W_ab
//   deformation F_a = sum_b V0_b (x_b - x_a) (x) C0_a^T grad0 W_ab     (exact for x = F X + c)
//   rates       L_a = Fdot_a F_a^-1,  Fdot_a = sum_b V0_b (v_b - v_a) (x) C0_a^T grad0 W_ab,
//               drho_a/dt = -rho_a tr L_a                                   (so rho = rho_s0 / J)
//   momentum    dv_a/dt = sum_b m_b (A_a + A_b) . grad0 W_ab + viscosity + hourglass + g,
//               A = P C0^T / rho_s0^2, P = J sigma F^-T the first Piola-Kirchhoff stress
// The neighbours are those of the reference configuration, so particles cannot pair up under
// tension (no artificial stress). A pair stretched beyond the cell list's cutoff drops out: the
// solid tears there. Zero-energy modes of the corrected sums are held by Ganzenmueller's (2015)
// penalty force with alpha = solid.hourglass:
//   dv_a/dt += alpha E / (2 rho_s0^2) sum_b m_b W0_ab / |X_ab|^2 (eps_ab . x_ab) x_ab / |x_ab|^2,
//   eps_ab = (F_a + F_b) X_ab - 2 x_ab,  x_ab = x_a - x_b.
// Monaghan's viscosity (Eq. 32) acts along the current x_ab with the reference kernel's F0.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/solid.hpp"
#include "biosph/physics/stage.hpp"

#include <array>
#include <cmath>
#include <cstdint>

namespace biosph::physics {

namespace tl_detail {
/// The nearest integer of a scalar or a batch.
template <class V>
V nearest(const V& v) {
  if constexpr (std::is_floating_point_v<V>)
    return std::nearbyint(v);
  else
    return xsimd::nearbyint(v);
}

/// X_a - X_b at its nearest periodic image along the periodic axes (period > 0).
template <class V, int Dim, class T>
std::array<V, Dim> reference_separation(const std::array<V, Dim>& xa, const std::array<V, Dim>& xb,
                                        const std::array<T, Dim>& period) {
  std::array<V, Dim> r;
  for (int d = 0; d < Dim; ++d) {
    r[d] = xa[d] - xb[d];
    if (period[d] > T(0))
      r[d] = r[d] - V(period[d]) * nearest(r[d] * V(T(1) / period[d]));
  }
  return r;
}

} // namespace tl_detail

/// What the total-Lagrangian pair passes share: the reference kernel, V0 = m / rho_s0, the
/// solid-neighbour mask and the periodic image of X_ab.
template <kernels::Real T, int Dim>
struct ReferencePairs {
  kernels::SmoothingKernel<T, Dim> kernel{T(1)}; ///< evaluated at |X_ab| (set by the pass)
  std::array<T, Dim> period{};                   ///< domain length along periodic axes, else 0
  T cutoff2 = 0;  ///< the cell list's cutoff^2: beyond it a pair is lost
  T inv_rho0 = 0; ///< 1 / rho_s0
  const T* mass = nullptr;
  const std::uint8_t* phase = nullptr;
  std::array<const T*, Dim> reference{};

  bool wants(std::size_t a) const { return phase[a] == std::uint8_t(kernels::Phase::biofilm); }

  /// Reference separation, W0, F0 and the weight of a pair: V0_b where b is a solid particle
  /// inside the current cutoff, else 0.
  template <class V>
  struct Reference {
    std::array<V, Dim> X;
    V w0, f0, v0;
  };
  template <class V>
  Reference<V> reference_pair(const kernels::Pair<V, Dim>& p, const std::array<V, Dim>& xa,
                              const std::array<V, Dim>& xb, const V& mb, const V& solid_b) const {
    Reference<V> ref;
    ref.X = tl_detail::reference_separation<V, Dim, T>(xa, xb, period);
    V r0sq = ref.X[0] * ref.X[0];
    for (int d = 1; d < Dim; ++d)
      r0sq = r0sq + ref.X[d] * ref.X[d];
    const auto k = kernel(r0sq);
    ref.w0 = k.w;
    ref.f0 = k.f;
    const V inside = kernels::select(p.r2 < V(cutoff2), V(T(1)), V(T(0)));
    ref.v0 = solid_b * inside * mb * V(inv_rho0);
    return ref;
  }
};

/// F_a and C0_a (at the full step), or L_a and drho_a/dt (at the half step, Rates = true), of
/// solid particles in one pair pass over the reference neighbours.
template <kernels::Real T, int Dim, bool Rates>
struct ReferenceKinematics : ReferencePairs<T, Dim> {
  // (x_b - x_a) (x) grad0 W, then (X_b - X_a) (x) grad0 W or (v_b - v_a) (x) grad0 W
  static constexpr int terms = 2 * Dim * Dim;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::value;
  static constexpr bool skip_empty_batches = true;
  std::array<const T*, Dim> velocity{};
  const T* density = nullptr;
  std::array<T*, Dim * Dim> first{};  ///< F (full step) or L (half step)
  std::array<T*, Dim * Dim> second{}; ///< C0 (full step); unused at the half step
  T* density_rate = nullptr;          ///< half step only

  template <class V>
  struct Side {
    V m, solid;
    std::array<V, Dim> X, v;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    Side<typename Ld::value_type> s;
    s.m = ld(this->mass, k);
    s.solid = phase_weight(ld(this->phase, k), kernels::Phase::biofilm);
    for (int d = 0; d < Dim; ++d) {
      s.X[d] = ld(this->reference[d], k);
      if constexpr (Rates)
        s.v[d] = ld(velocity[d], k);
    }
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const auto ref = this->reference_pair(p, a.X, b.X, b.m, b.solid);
    const V vf = ref.v0 * ref.f0;
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i)
      for (int j = 0; j < Dim; ++j) {
        const V grad_j = vf * ref.X[j];
        c[i * Dim + j] = V(T(0)) - p.r[i] * grad_j; // x_b - x_a = -r_ab
        c[Dim * Dim + i * Dim + j] =
            Rates ? (b.v[i] - a.v[i]) * grad_j : V(T(0)) - ref.X[i] * grad_j;
      }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    std::array<T, Dim * Dim> identity{};
    for (int i = 0; i < Dim; ++i)
      identity[i * Dim + i] = T(1);
    auto inv = identity;
    // Both sums scale as (length)^0: M0 = F_raw = I on a full lattice. An isolated particle
    // (every bond torn) keeps F = I and L = 0.
    const bool ok = invert_small<T, Dim>(s.data() + (Rates ? 0 : Dim * Dim), inv);
    if constexpr (Rates) {
      // L = Fdot F^-1 = (Fdot_raw C0)(F_raw C0)^-1 = Fdot_raw F_raw^-1: C0 cancels.
      T trace = 0;
      for (int i = 0; i < Dim; ++i)
        for (int j = 0; j < Dim; ++j) {
          T l = 0;
          for (int k = 0; k < Dim; ++k)
            l += ok ? s[Dim * Dim + i * Dim + k] * inv[k * Dim + j] : T(0);
          first[i * Dim + j][a] = l;
          if (i == j)
            trace += l;
        }
      density_rate[a] = -density[a] * trace;
    } else {
      for (int i = 0; i < Dim; ++i)
        for (int j = 0; j < Dim; ++j) {
          T f = 0;
          for (int k = 0; k < Dim; ++k)
            f += s[i * Dim + k] * inv[k * Dim + j];
          first[i * Dim + j][a] = ok ? f : identity[i * Dim + j];
          second[i * Dim + j][a] = inv[i * Dim + j];
        }
    }
  }
};

/// A = J sigma F^-T C0^T / rho_s0^2 of solid particles (sigma = S - P I, in-plane). At particles
/// with a fluid neighbour C0 is left out, as the updated-Lagrangian solid leaves its
/// correction out there (SolidStressTerm): the fluid's interface force carries the traction.
template <kernels::Real T, int Dim>
struct ReferenceStressTerm {
  using view_type = kernels::View<T, Dim, In<fld::Pressure>, In<fld::Stress>,
                                  In<fld::DeformationGradient>, In<fld::GradientCorrection>,
                                  In<fld::PhaseTag>, In<fld::Flags>, Out<fld::StressTerm>>;
  static constexpr const char* name = "reference_stress_term";
  double rho0 = 1000;
  bool corrected = true;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    const std::uint8_t* flags = v.template get<fld::Flags>();
    const T inv2 = T(1 / (rho0 * rho0));
    for (std::size_t a = first; a < last; ++a) {
      if (phase[a] != std::uint8_t(kernels::Phase::biofilm))
        continue;
      std::array<T, Dim * Dim> F, F_inv;
      for (int c = 0; c < Dim * Dim; ++c)
        F[c] = v.template get<fld::DeformationGradient>(c)[a];
      if (!invert_small<T, Dim>(F.data(), F_inv))
        F_inv = F; // a collapsed particle (|J| <= 1e-3): P = J sigma F^-T is about 0 anyway
      const T J = determinant_small<T, Dim>(F.data());
      const bool correct = corrected && !(flags[a] & kernels::flag::fluid_interface);
      T sigma[Dim][Dim], P[Dim][Dim];
      cauchy_stress(v, a, sigma);
      for (int i = 0; i < Dim; ++i)
        for (int j = 0; j < Dim; ++j) {
          T sum = 0; // (sigma F^-T)_ij = sum_k sigma_ik F^-1_jk
          for (int k = 0; k < Dim; ++k)
            sum += sigma[i][k] * F_inv[j * Dim + k];
          P[i][j] = J * sum;
        }
      store_stress_term(v, a, P, correct, inv2);
    }
  }
};

/// Stress, artificial viscosity and hourglass accelerations of solid particles over their
/// reference neighbours.
template <kernels::Real T, int Dim>
struct ReferenceMomentum : ReferencePairs<T, Dim> {
  static constexpr int terms = Dim;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::value;
  static constexpr bool skip_empty_batches = true;
  std::array<const T*, Dim> velocity{};
  std::array<const T*, Dim * Dim> stress_term{};
  std::array<const T*, Dim * Dim> deformation{};
  std::array<T*, Dim> acceleration{};
  T h = 0, eps = 0;        ///< smoothing length, 0.01 h^2
  T alpha_c = 0, beta = 0; ///< alpha c0, beta of Eq. 32
  T rho0 = 1000;
  T hourglass = 0; ///< alpha E / (2 rho_s0^2) of the penalty force
  T tiny = 0;      ///< floor of |X_ab|^2 and |x_ab|^2 (the particle itself)

  template <class V>
  struct Side {
    V m, solid;
    std::array<V, Dim> X, v;
    std::array<V, Dim * Dim> A, F;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    Side<typename Ld::value_type> s;
    s.m = ld(this->mass, k);
    s.solid = phase_weight(ld(this->phase, k), kernels::Phase::biofilm);
    for (int d = 0; d < Dim; ++d) {
      s.X[d] = ld(this->reference[d], k);
      s.v[d] = ld(velocity[d], k);
    }
    for (int c = 0; c < Dim * Dim; ++c) {
      s.A[c] = ld(stress_term[c], k);
      s.F[c] = ld(deformation[c], k);
    }
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V zero(T(0));
    const auto ref = this->reference_pair(p, a.X, b.X, b.m, b.solid);
    const V mb = ref.v0 * V(rho0); // m_b where the pair counts, else 0
    // Eq. 32 on the current pair, approaching pairs only
    V v_dot_r = zero;
    for (int d = 0; d < Dim; ++d)
      v_dot_r = v_dot_r + (a.v[d] - b.v[d]) * p.r[d];
    const V mu = V(h) * v_dot_r / (p.r2 + V(eps));
    const V pi = kernels::select(v_dot_r < zero, (V(beta) * mu - V(alpha_c)) * mu / V(rho0), zero);
    // penalty: eps_ab = (F_a + F_b) X_ab - 2 x_ab, projected on x_ab
    V eps_dot_r = zero, r0sq = zero;
    for (int i = 0; i < Dim; ++i) {
      V e = V(T(-2)) * p.r[i];
      for (int j = 0; j < Dim; ++j)
        e = e + (a.F[i * Dim + j] + b.F[i * Dim + j]) * ref.X[j];
      eps_dot_r = eps_dot_r + e * p.r[i];
      r0sq = r0sq + ref.X[i] * ref.X[i];
    }
    const V penalty = V(hourglass) * mb * ref.w0 * eps_dot_r /
                      (kernels::max(r0sq, V(tiny)) * kernels::max(p.r2, V(tiny)));
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i) {
      V t = zero;
      for (int j = 0; j < Dim; ++j)
        t = t + (a.A[i * Dim + j] + b.A[i * Dim + j]) * ref.X[j];
      c[i] = mb * ref.f0 * (t - pi * p.r[i]) + penalty * p.r[i];
    }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    for (int d = 0; d < Dim; ++d)
      acceleration[d][a] += s[d];
  }
};

// --- Compiled passes and their stages ------------------------------------------------------------

template <kernels::Real T, int Dim>
using ReferenceRatesView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>, In<fld::Density>,
                  In<fld::ReferencePosition>, In<fld::PhaseTag>, Out<fld::VelocityGradient>,
                  Out<fld::DensityRate>>;
template <kernels::Real T, int Dim>
using ReferenceDeformationView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Mass>, In<fld::ReferencePosition>,
                  In<fld::PhaseTag>, Out<fld::DeformationGradient>, Out<fld::GradientCorrection>>;
template <kernels::Real T, int Dim>
using ReferenceMomentumView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>,
                  In<fld::ReferencePosition>, In<fld::StressTerm>, In<fld::DeformationGradient>,
                  In<fld::PhaseTag>, Out<fld::Acceleration>>;

/// The reference configuration's shared settings: kernel, solid, periodic lengths.
template <kernels::Real T, int Dim>
struct ReferenceSetting {
  kernels::SmoothingKernel<T, Dim> kernel;
  SolidParams solid;
  std::array<T, Dim> period{}; ///< domain length along periodic axes, else 0
  kernels::Backend backend = kernels::Backend::simd;
};

/// L and drho/dt of the solid particles of `block` (half step).
template <kernels::Real T, int Dim>
void reference_rates(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                     const ReferenceRatesView<T, Dim>& view, CellBlock block);
/// F and C0 of the solid particles of `block` (full step).
template <kernels::Real T, int Dim>
void reference_deformation(const kernels::CellList<T, Dim>& cells,
                           const ReferenceSetting<T, Dim>& s,
                           const ReferenceDeformationView<T, Dim>& view, CellBlock block);
/// Adds the solid accelerations to the solid particles of `block`.
template <kernels::Real T, int Dim>
void reference_momentum(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                        const ReferenceMomentumView<T, Dim>& view, CellBlock block);

template <kernels::Real T, int Dim>
struct ReferenceRatesStage {
  using view_type = ReferenceRatesView<T, Dim>;
  static constexpr const char* name = "reference_rates";
  ReferenceSetting<T, Dim> setting;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    reference_rates(cells, setting, v, block);
  }
};

template <kernels::Real T, int Dim>
struct ReferenceDeformationStage {
  using view_type = ReferenceDeformationView<T, Dim>;
  static constexpr const char* name = "reference_deformation";
  ReferenceSetting<T, Dim> setting;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    reference_deformation(cells, setting, v, block);
  }
};

template <kernels::Real T, int Dim>
struct ReferenceMomentumStage {
  using view_type = ReferenceMomentumView<T, Dim>;
  static constexpr const char* name = "reference_momentum";
  ReferenceSetting<T, Dim> setting;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    reference_momentum(cells, setting, v, block);
  }
};

} // namespace biosph::physics
