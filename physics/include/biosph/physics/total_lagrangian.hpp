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
// The neighbours are those of the reference configuration, found once (ReferenceNeighbours), so
// particles cannot pair up under tension (no artificial stress) and a stretched pair never drops
// out: the solid does not tear. Zero-energy modes of the corrected sums are held by Ganzenmueller's
// (2015) penalty force with alpha = solid.hourglass:
//   dv_a/dt += alpha E / (2 rho_s0^2) sum_b m_b W0_ab / |X_ab|^2 (eps_ab . x_ab) x_ab / |x_ab|^2,
//   eps_ab = (F_a + F_b) X_ab - 2 x_ab,  x_ab = x_a - x_b.
// Monaghan's viscosity (Eq. 32) acts along the current x_ab with the reference kernel's F0.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/parallel_for.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/solid.hpp"
#include "biosph/physics/stage.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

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

/// The total-Lagrangian solid's neighbours: every pair of solid particles whose reference
/// separation |X_ab| (nearest periodic image) lies inside the kernel's support, found from X
/// once and kept for good, with X_ab, W0_ab and F0_ab of each pair. A pair therefore acts however
/// far the solid stretches; in the cell list it would drop out beyond the cutoff and the solid
/// would tear there (docs/solid.md, "The reference neighbours"). Rows are kept by particle id;
/// bind() maps them to the buffer's current order whenever that order or the buffer's size has
/// changed (the generation), and builds the list anew when the buffer's solid particles are then
/// no longer those listed (particles made or removed; a phase changed in place is seen at the
/// next re-order). A particle that stops being a solid (erosion) drops out through its phase
/// tag at once: the evaluators weigh every pair by it. One
/// list serves the three passes of a solid: the stages share it (ReferenceSetting::neighbours).
template <kernels::Real T, int Dim>
class ReferenceNeighbours {
 public:
  /// What a pass reads: the rows of the solid particles in the current order (ascending index),
  /// each summing over entries [begin, end); per entry b's current index, X_ab, W0 and F0.
  struct Row {
    std::uint32_t index, begin, end;
  };
  /// Entries past the last one that a pass's batch may read (and masks): up to 16 lanes.
  static constexpr std::size_t padding = 16;
  struct Bound {
    const Row* rows_begin = nullptr;
    const Row* rows_end = nullptr;
    const std::uint32_t* neighbour = nullptr;
    std::array<const T*, Dim> X{};
    const T* w0 = nullptr;
    const T* f0 = nullptr;
  };
  /// The buffer a pass runs on: its order (generation), ids, phases and reference positions.
  struct Particles {
    std::size_t size = 0;
    std::uint64_t generation = 0;
    const std::uint64_t* id = nullptr;
    const std::uint8_t* phase = nullptr;
    std::array<const T*, Dim> reference{};
  };

  /// The list in the particles' current order. Thread-safe: the first pass after a re-sort
  /// translates it, concurrent blocks wait for that and then read.
  Bound bind(const kernels::SmoothingKernel<T, Dim>& kernel, const std::array<T, Dim>& period,
             const Particles& p);
  std::size_t pair_count() const { return neighbour_row_.size(); }
  std::uint64_t builds() const { return builds_; } ///< how often the list was made from X

 private:
  void build(const kernels::SmoothingKernel<T, Dim>& kernel, const std::array<T, Dim>& period,
             const Particles& p);
  bool translate(const Particles& p); // false: the solid particles are not those listed

  std::mutex mutex_;
  // what the translation was made for
  std::uint64_t bound_generation_ = 0;
  const std::uint64_t* bound_ids_ = nullptr;
  std::size_t bound_size_ = 0;
  bool bound_ = false;
  std::uint64_t builds_ = 0;
  // by row (ascending id) and entry
  std::vector<std::uint64_t> row_id_;
  std::vector<std::uint32_t> row_offset_, neighbour_row_;
  std::array<std::vector<T>, Dim> X_;
  std::vector<T> w0_, f0_;
  // the current order's
  std::vector<Row> rows_;
  std::vector<std::uint32_t> neighbour_;
  std::vector<std::uint32_t> row_index_; // current index of each row's particle
};

/// One pair of the reference list in a pass: the current separation x_ab = x_a - x_b (nearest
/// periodic image) and its square, and the pair's reference X_ab, W0 and F0.
template <class V, int Dim>
struct ReferencePair {
  std::array<V, Dim> r;
  V r2;
  std::array<V, Dim> X;
  V w0, f0;
};

/// What the total-Lagrangian pair evaluators share: V0_b = m_b / rho_s0 of solid neighbours.
template <kernels::Real T, int Dim>
struct ReferencePairs {
  T inv_rho0 = 0; ///< 1 / rho_s0
  const T* mass = nullptr;
  const std::uint8_t* phase = nullptr;

  bool wants(std::size_t a) const { return phase[a] == std::uint8_t(kernels::Phase::biofilm); }

  /// V0_b where b is (still) a solid particle, else 0.
  template <class V>
  V volume(const V& mb, const V& solid_b) const {
    return solid_b * mb * V(inv_rho0);
  }
};

/// F_a and C0_a (at the full step), or L_a and drho_a/dt (at the half step, Rates = true), of
/// solid particles in one pair pass over the reference neighbours.
template <kernels::Real T, int Dim, bool Rates>
struct ReferenceKinematics : ReferencePairs<T, Dim> {
  // (x_b - x_a) (x) grad0 W, then (X_b - X_a) (x) grad0 W or (v_b - v_a) (x) grad0 W
  static constexpr int terms = 2 * Dim * Dim;
  std::array<const T*, Dim> velocity{};
  const T* density = nullptr;
  std::array<T*, Dim * Dim> first{};  ///< F (full step) or L (half step)
  std::array<T*, Dim * Dim> second{}; ///< C0 (full step); unused at the half step
  T* density_rate = nullptr;          ///< half step only

  template <class V>
  struct Side {
    V m, solid;
    std::array<V, Dim> v;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    Side<typename Ld::value_type> s;
    s.m = ld(this->mass, k);
    s.solid = phase_weight(ld(this->phase, k), kernels::Phase::biofilm);
    if constexpr (Rates)
      for (int d = 0; d < Dim; ++d)
        s.v[d] = ld(velocity[d], k);
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const ReferencePair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V vf = this->volume(b.m, b.solid) * p.f0;
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i)
      for (int j = 0; j < Dim; ++j) {
        const V grad_j = vf * p.X[j];
        c[i * Dim + j] = V(T(0)) - p.r[i] * grad_j; // x_b - x_a = -r_ab
        c[Dim * Dim + i * Dim + j] = Rates ? (b.v[i] - a.v[i]) * grad_j : V(T(0)) - p.X[i] * grad_j;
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
/// with a fluid neighbour C0 is left out unless `correct_at_interface`, as the updated-Lagrangian
/// solid leaves its correction out there (SolidStressTerm): the fluid's interface force carries
/// the traction.
template <kernels::Real T, int Dim>
struct ReferenceStressTerm {
  using view_type = kernels::View<T, Dim, In<fld::Pressure>, In<fld::Stress>,
                                  In<fld::DeformationGradient>, In<fld::GradientCorrection>,
                                  In<fld::PhaseTag>, In<fld::Flags>, Out<fld::StressTerm>>;
  static constexpr const char* name = "reference_stress_term";
  static constexpr Granularity granularity = Granularity::particles;
  double rho0 = 1000;
  bool corrected = true;
  bool correct_at_interface = false;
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
      const bool correct =
          corrected && (correct_at_interface || !(flags[a] & kernels::flag::fluid_interface));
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
    std::array<V, Dim> v;
    std::array<V, Dim * Dim> A, F;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    Side<typename Ld::value_type> s;
    s.m = ld(this->mass, k);
    s.solid = phase_weight(ld(this->phase, k), kernels::Phase::biofilm);
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(velocity[d], k);
    for (int c = 0; c < Dim * Dim; ++c) {
      s.A[c] = ld(stress_term[c], k);
      s.F[c] = ld(deformation[c], k);
    }
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const ReferencePair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V zero(T(0));
    const V mb = this->volume(b.m, b.solid) * V(rho0); // m_b of a solid neighbour, else 0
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
        e = e + (a.F[i * Dim + j] + b.F[i * Dim + j]) * p.X[j];
      eps_dot_r = eps_dot_r + e * p.r[i];
      r0sq = r0sq + p.X[i] * p.X[i];
    }
    const V penalty = V(hourglass) * mb * p.w0 * eps_dot_r /
                      (kernels::max(r0sq, V(tiny)) * kernels::max(p.r2, V(tiny)));
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i) {
      V t = zero;
      for (int j = 0; j < Dim; ++j)
        t = t + (a.A[i * Dim + j] + b.A[i * Dim + j]) * p.X[j];
      c[i] = mb * p.f0 * (t - pi * p.r[i]) + penalty * p.r[i];
    }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    for (int d = 0; d < Dim; ++d)
      acceleration[d][a] += s[d];
  }
};

// --- Compiled passes and their stages ------------------------------------------------------------

// Every pass reads the ids, phases and reference positions its list is bound with.
template <kernels::Real T, int Dim>
using ReferenceRatesView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>, In<fld::Density>,
                  In<fld::ReferencePosition>, In<fld::PhaseTag>, In<fld::Id>,
                  Out<fld::VelocityGradient>, Out<fld::DensityRate>>;
template <kernels::Real T, int Dim>
using ReferenceDeformationView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Mass>, In<fld::ReferencePosition>,
                  In<fld::PhaseTag>, In<fld::Id>, Out<fld::DeformationGradient>,
                  Out<fld::GradientCorrection>>;
template <kernels::Real T, int Dim>
using ReferenceMomentumView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>,
                  In<fld::ReferencePosition>, In<fld::StressTerm>, In<fld::DeformationGradient>,
                  In<fld::PhaseTag>, In<fld::Id>, Out<fld::Acceleration>>;

/// The reference configuration's shared settings: kernel, solid, periodic lengths, and the
/// neighbour list, which copies of a setting share (the stages of one solid).
template <kernels::Real T, int Dim>
struct ReferenceSetting {
  kernels::SmoothingKernel<T, Dim> kernel;
  SolidParams solid;
  std::array<T, Dim> period{};                       ///< domain length along periodic axes, else 0
  kernels::Backend backend = kernels::Backend::simd; ///< scalar: the reference loop
  std::shared_ptr<ReferenceNeighbours<T, Dim>> neighbours =
      std::make_shared<ReferenceNeighbours<T, Dim>>();
};

// The passes run over the solid particles of the cells of `block` (the cell list gives only
// the block's particle range and the particles' order) and their reference neighbours, those
// particles' rows split into chunks by `parallel`. Each row sums in its list's order, so any
// split gives the same bits.

/// L and drho/dt of the solid particles of `block` (half step).
template <kernels::Real T, int Dim>
void reference_rates(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                     const ReferenceRatesView<T, Dim>& view, CellBlock block,
                     const kernels::ParallelFor& parallel = kernels::serial_for);
/// F and C0 of the solid particles of `block` (full step).
template <kernels::Real T, int Dim>
void reference_deformation(const kernels::CellList<T, Dim>& cells,
                           const ReferenceSetting<T, Dim>& s,
                           const ReferenceDeformationView<T, Dim>& view, CellBlock block,
                           const kernels::ParallelFor& parallel = kernels::serial_for);
/// Adds the solid accelerations to the solid particles of `block`.
template <kernels::Real T, int Dim>
void reference_momentum(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                        const ReferenceMomentumView<T, Dim>& view, CellBlock block,
                        const kernels::ParallelFor& parallel = kernels::serial_for);

// The stages run once over every cell (Granularity::whole) and split the solid's rows through
// `parallel` (a model passes graph::parallel_chunks): a solid lies in few of the cell blocks a
// per-block stage would get, so those blocks left one thread the work (the example 3.1 block
// holds 900 of 21,200 particles).

template <kernels::Real T, int Dim>
struct ReferenceRatesStage {
  using view_type = ReferenceRatesView<T, Dim>;
  static constexpr const char* name = "reference_rates";
  static constexpr Granularity granularity = Granularity::whole;
  ReferenceSetting<T, Dim> setting;
  kernels::ParallelFor parallel = kernels::serial_for; ///< how the rows are split
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    reference_rates(cells, setting, v, block, parallel);
  }
};

template <kernels::Real T, int Dim>
struct ReferenceDeformationStage {
  using view_type = ReferenceDeformationView<T, Dim>;
  static constexpr const char* name = "reference_deformation";
  static constexpr Granularity granularity = Granularity::whole;
  ReferenceSetting<T, Dim> setting;
  kernels::ParallelFor parallel = kernels::serial_for; ///< how the rows are split
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    reference_deformation(cells, setting, v, block, parallel);
  }
};

template <kernels::Real T, int Dim>
struct ReferenceMomentumStage {
  using view_type = ReferenceMomentumView<T, Dim>;
  static constexpr const char* name = "reference_momentum";
  static constexpr Granularity granularity = Granularity::whole;
  ReferenceSetting<T, Dim> setting;
  kernels::ParallelFor parallel = kernels::serial_for; ///< how the rows are split
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    reference_momentum(cells, setting, v, block, parallel);
  }
};

} // namespace biosph::physics
