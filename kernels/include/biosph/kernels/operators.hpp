#pragma once
// The first SPH operators (MODEL.md secs. 3 and 4) as pair evaluators, and the compiled passes
// that run them. A pass takes a cell list, a kernel, the view it declares, a backend and a block
// of cells; the caller (a graph node, a host loop) decides how blocks map onto threads.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/pair_once.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"

#include <array>
#include <cstddef>
#include <span>

namespace biosph::kernels {

// --- Evaluators ----------------------------------------------------------------------------------

/// Summation density, MODEL.md sec. 4, Eq. 13: rho_a = sum_b m_b W_ab (own term included)
/// [kg/m^d].
template <Real T, int Dim>
struct SummationDensity {
  static constexpr int terms = 1;
  static constexpr KernelTerms kernel_terms = KernelTerms::value;
  const T* mass;
  T* density;

  template <class V>
  struct Side {
    V m;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    return {ld(mass, k)};
  }
  template <class V>
  std::array<V, terms> operator()(const Pair<V, Dim>& p, const Side<V>&, const Side<V>& b) const {
    return {b.m * p.w};
  }
  void store(std::size_t a, const std::array<T, terms>& s) const { density[a] = s[0]; }
};

/// Continuity, MODEL.md sec. 4, Eq. 12: drho_a/dt = sum_b m_b v_ab . grad_a W_ab [kg/m^d/s].
/// Its pair term v_ab . grad_a W_ab is even in (a, b), so each_pair_once can run it too.
template <Real T, int Dim>
struct ContinuityRate {
  static constexpr int terms = 1;
  static constexpr PairSymmetry symmetry = PairSymmetry::symmetric;
  static constexpr KernelTerms kernel_terms = KernelTerms::gradient;
  std::array<const T*, Dim> velocity;
  const T* mass;
  T* density_rate;

  template <class V>
  struct Side {
    V m;
    std::array<V, Dim> v;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    Side<typename Ld::value_type> s{ld(mass, k), {}};
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(velocity[d], k);
    return s;
  }
  /// v_ab . grad_a W_ab = F (v_ab . r_ab): a gains m_b times it, b m_a times it.
  template <class V>
  std::array<V, terms> pair(const Pair<V, Dim>& p, const Side<V>& a, const Side<V>& b) const {
    V v_dot_r = (a.v[0] - b.v[0]) * p.r[0];
    for (int d = 1; d < Dim; ++d)
      v_dot_r = v_dot_r + (a.v[d] - b.v[d]) * p.r[d];
    return {p.f * v_dot_r};
  }
  template <class V>
  std::array<V, terms> operator()(const Pair<V, Dim>& p, const Side<V>& a, const Side<V>& b) const {
    return {b.m * pair(p, a, b)[0]};
  }
  void store(std::size_t a, const std::array<T, terms>& s) const { density_rate[a] = s[0]; }
};

/// Velocity gradient, MODEL.md sec. 3 (Eq. 7, zeroth-order consistent):
/// L_a^{ij} = sum_b V_b (v_b - v_a)^i (grad_a W_ab)^j, V_b = m_b / rho_b [1/s], row-major.
template <Real T, int Dim>
struct VelocityGradientSum {
  static constexpr int terms = Dim * Dim;
  // Dim^2 sums make the pair work heavy enough that skipping empty batches pays: measured
  // 77 -> 61 ms per 1e5-particle pass in double, neutral in float (bench_kernels, 1 thread).
  static constexpr bool skip_empty_batches = true;
  std::array<const T*, Dim> velocity;
  const T* mass;
  const T* density;
  std::array<T*, Dim * Dim> gradient;

  template <class V>
  struct Side {
    V m, rho;
    std::array<V, Dim> v;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    Side<typename Ld::value_type> s{ld(mass, k), ld(density, k), {}};
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(velocity[d], k);
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const Pair<V, Dim>& p, const Side<V>& a, const Side<V>& b) const {
    const V vf = b.m / b.rho * p.f;
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i) {
      const V dv = vf * (b.v[i] - a.v[i]);
      for (int j = 0; j < Dim; ++j)
        c[i * Dim + j] = dv * p.r[j];
    }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    for (int t = 0; t < terms; ++t)
      gradient[t][a] = s[t];
  }
};

/// Laplacian of a scalar, MODEL.md sec. 3, Eq. 4 (Brookshaw/Morris form):
/// (lap f)_a = sum_b 2 V_b (f_a - f_b) (r_ab . grad_a W_ab) / (r^2 + eps), eps = 0.01 h^2.
/// Sign: r_ab . grad_a W < 0, so a particle below its neighbours gets a positive Laplacian.
template <Real T, int Dim>
struct ScalarLaplacian {
  static constexpr int terms = 1;
  const T* mass;
  const T* density;
  const T* f;
  T* laplacian;
  T eps; ///< regularisation 0.01 h^2 [m^2]

  template <class V>
  struct Side {
    V m, rho, f;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    return {ld(mass, k), ld(density, k), ld(f, k)};
  }
  template <class V>
  std::array<V, terms> operator()(const Pair<V, Dim>& p, const Side<V>& a, const Side<V>& b) const {
    // r_ab . grad_a W = F r^2; one division for V_b and the regularised 1/r^2
    return {V(T(2)) * b.m * (a.f - b.f) * p.f * p.r2 / (b.rho * (p.r2 + V(eps)))};
  }
  void store(std::size_t a, const std::array<T, terms>& s) const { laplacian[a] = s[0]; }
};

/// Largest Euclidean norm of a vector field over particles (a reduce evaluator, for the
/// time-step rule of sec. 10: |v|max and |a|max).
template <Real T, int Dim>
struct MaxNorm {
  std::array<const T*, Dim> velocity; ///< components of the vector field
  template <class Ld>
  std::array<typename Ld::value_type, Dim> load(std::size_t k, const Ld& ld) const {
    std::array<typename Ld::value_type, Dim> v;
    for (int d = 0; d < Dim; ++d)
      v[d] = ld(velocity[d], k);
    return v;
  }
  template <class V>
  V operator()(const std::array<V, Dim>& v) const {
    V s = v[0] * v[0];
    for (int d = 1; d < Dim; ++d)
      s = s + v[d] * v[d];
    return sqrt(s);
  }
};

// --- Compiled passes
// ------------------------------------------------------------------------------

/// Name of the xsimd architecture the SIMD passes were compiled for (e.g. "avx512bw", "sse2").
const char* simd_arch_name();
/// Lanes of the SIMD passes for T.
template <Real T>
std::size_t simd_lanes();

/// All non-empty cells of a cell list, as one block.
template <class Cells>
CellBlock all_cells(const Cells& cells) {
  return {0, cells.cell_count()};
}

template <Real T, int Dim>
using DensityView = View<T, Dim, In<field::Position>, In<field::Mass>, Out<field::Density>>;
template <Real T, int Dim>
using ContinuityView = View<T, Dim, In<field::Position>, In<field::Velocity>, In<field::Mass>,
                            Out<field::DensityRate>>;
template <Real T, int Dim>
using VelocityGradientView = View<T, Dim, In<field::Position>, In<field::Velocity>, In<field::Mass>,
                                  In<field::Density>, Out<field::VelocityGradient>>;
template <Real T, int Dim>
using LaplacianView = View<T, Dim, In<field::Position>, In<field::Mass>, In<field::Density>>;
template <Real T, int Dim>
using SpeedView = View<T, Dim, In<field::Velocity>>;
template <Real T, int Dim>
using AccelerationView = View<T, Dim, In<field::Acceleration>>;

// Each pass checks that the cell list matches the view's generation (StaleCellList otherwise)
// and that every field of the view is bound.

/// rho_a (Eq. 13) for the particles of `block`.
template <Real T, int Dim>
void summation_density(const CellList<T, Dim>& cells, const SmoothingKernel<T, Dim>& kernel,
                       const DensityView<T, Dim>& view, Backend backend, CellBlock block);
/// drho_a/dt (Eq. 12) for the particles of `block`.
template <Real T, int Dim>
void continuity_rate(const CellList<T, Dim>& cells, const SmoothingKernel<T, Dim>& kernel,
                     const ContinuityView<T, Dim>& view, Backend backend, CellBlock block);
/// L_a (Eq. 7) for the particles of `block`.
template <Real T, int Dim>
void velocity_gradient(const CellList<T, Dim>& cells, const SmoothingKernel<T, Dim>& kernel,
                       const VelocityGradientView<T, Dim>& view, Backend backend, CellBlock block);
/// (lap f)_a (Eq. 4) of the scalar field f into out, for the particles of `block`.
template <Real T, int Dim>
void scalar_laplacian(const CellList<T, Dim>& cells, const SmoothingKernel<T, Dim>& kernel,
                      const LaplacianView<T, Dim>& view, std::span<const T> f, std::span<T> out,
                      Backend backend, CellBlock block);
/// max |v| over particles [begin, end) (lowest() if the range is empty).
template <Real T, int Dim>
T max_speed(const SpeedView<T, Dim>& view, Backend backend, std::size_t begin, std::size_t end);
/// max |a| over particles [begin, end) (lowest() if the range is empty).
template <Real T, int Dim>
T max_acceleration(const AccelerationView<T, Dim>& view, Backend backend, std::size_t begin,
                   std::size_t end);

// The passes are declared, not defined, here: src/operators.cpp instantiates them for float and
// double in 2D and 3D, compiled once with the build's instruction set, so no caller ever
// instantiates a SIMD batch type of its own flags through them.

} // namespace biosph::kernels
