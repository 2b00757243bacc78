// The direct quasi-steady nutrient solve of nutrient_solve.hpp: Newton steps on the symmetric,
// volume-weighted SPH Laplacian, assembled as an Eigen sparse matrix.

#include "biosph/physics/nutrient_solve.hpp"

#include "biosph/kernels/operators.hpp"
#include "biosph/physics/surface.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace biosph::physics {

namespace {

/// The biofilm's pairs with their weights w_ab (nutrient_solve.hpp), each pair once (a < b),
/// and each free particle's weight toward the bulk beyond the surface: -2 V_a (S_full - S_a)
/// where it has a boundary neighbour (NutrientRateEval), else 0.
struct WeightedPair {
  std::uint32_t a, b;
  double w;
};
struct Weights {
  std::vector<WeightedPair> pairs;
  std::vector<double> bulk;
};

template <kernels::Real T, int Dim>
Weights laplacian_weights(const kernels::CellList<T, Dim>& cells,
                          const kernels::SmoothingKernel<T, Dim>& kernel,
                          const kernels::ParticleBuffer<T, Dim>& buf, double dx) {
  namespace f = kernels::field;
  kernels::PositionArrays<T, Dim> x;
  for (int d = 0; d < Dim; ++d)
    x[d] = buf.template span<f::Position>(d).data();
  const auto m = buf.template span<f::Mass>();
  const auto rho = buf.template span<f::Density>();
  const auto phase = buf.template span<f::PhaseTag>();
  const auto boundary = buf.template span<field::NutrientBoundary>();
  auto is = [&](std::size_t i, kernels::Phase p) { return phase[i] == std::uint8_t(p); };
  const double eps = 0.01 * double(kernel.h()) * double(kernel.h());
  Weights out;
  std::vector<double> filled(buf.size(), 0.0);
  std::vector<std::uint8_t> near(buf.size(), 0);
  for_each_neighbour_pair(cells, x, kernel.support(),
                          [&](std::size_t a, std::size_t b, const std::array<T, Dim>&, T r2) {
                            if (!is(a, kernels::Phase::biofilm))
                              return;
                            const double weight =
                                double(kernel(r2).f) * double(r2) / (double(r2) + eps);
                            const double Vb = double(m[b]) / double(rho[b]);
                            if (is(b, kernels::Phase::biofilm) || is(b, kernels::Phase::wall))
                              filled[a] += Vb * weight;
                            near[a] |= boundary[b];
                            if (a < b && is(b, kernels::Phase::biofilm)) {
                              const double w = -2 * double(m[a]) / double(rho[a]) * Vb * weight;
                              if (w > 0)
                                out.pairs.push_back({std::uint32_t(a), std::uint32_t(b), w});
                            }
                          });
  const double full = full_support_weight(kernel, dx);
  out.bulk.assign(buf.size(), 0.0);
  for (std::size_t a = 0; a < buf.size(); ++a)
    if (near[a] && !boundary[a])
      out.bulk[a] = -2 * double(m[a]) / double(rho[a]) * std::min(full - filled[a], 0.0);
  return out;
}

} // namespace

template <kernels::Real T, int Dim>
std::size_t mark_nutrient_boundary(const kernels::CellList<T, Dim>& cells,
                                   const kernels::SmoothingKernel<T, Dim>& kernel,
                                   const NutrientBoundaryView<T, Dim>& view,
                                   const NutrientParams& params, const Domain& domain, double dx) {
  const auto body = body_arrays(view);
  const auto surface = params.surface == SurfaceMethod::alpha_shape
                           ? free_surface_by_alpha_shape(body, params.alpha * dx, domain)
                           : free_surface_by_neighbours(cells, kernel, body);
  const std::uint8_t* flags = view.template get<field::Flags>();
  std::uint8_t* boundary = view.template get<field::NutrientBoundary>();
  std::size_t count = 0;
  for (std::size_t i = 0; i < body.size; ++i) {
    const bool held = body.phase[i] == std::uint8_t(kernels::Phase::biofilm) &&
                      (surface[i] || (flags[i] & kernels::flag::fluid_interface));
    boundary[i] = held;
    count += held;
  }
  return count;
}

template <kernels::Real T, int Dim>
double nutrient_residual(const kernels::CellList<T, Dim>& cells,
                         const kernels::SmoothingKernel<T, Dim>& kernel,
                         kernels::ParticleBuffer<T, Dim>& buf, const NutrientParams& params,
                         double dx) {
  namespace f = kernels::field;
  const auto view = make_view<NutrientRateView<T, Dim>>(buf);
  nutrient_rate(cells, kernel, view, params, full_support_weight(kernel, dx),
                kernels::Backend::simd, kernels::all_cells(cells));
  const kernels::ParticleBuffer<T, Dim>& read = buf;
  return nutrient_imbalance<T>(
      read.template span<f::PhaseTag>(), read.template span<field::NutrientBoundary>(),
      read.template span<field::NutrientRate>(), read.template span<field::Biomass>(), params);
}

template <kernels::Real T, int Dim>
NutrientSolveReport solve_nutrient_direct(const kernels::CellList<T, Dim>& cells,
                                          const kernels::SmoothingKernel<T, Dim>& kernel,
                                          kernels::ParticleBuffer<T, Dim>& buf,
                                          const NutrientParams& params, double dx,
                                          LinearSolver linear) {
  namespace f = kernels::field;
  cells.check(buf.generation());
  buf.template add<field::NutrientRatio>();
  buf.template add<field::NutrientBoundary>();
  buf.template add<field::Biomass>();
  const std::size_t n = buf.size();
  const auto phase = buf.template span<f::PhaseTag>();
  const auto m = buf.template span<f::Mass>();
  const auto rho = buf.template span<f::Density>();
  const auto boundary = buf.template span<field::NutrientBoundary>();
  const auto X = buf.template span<field::Biomass>();
  auto c = buf.template span<field::NutrientRatio>();

  // the unknowns: free biofilm particles, numbered in buffer order
  NutrientSolveReport report;
  std::vector<std::int64_t> unknown(n, -1);
  std::vector<std::uint32_t> particle;
  for (std::size_t i = 0; i < n; ++i) {
    if (phase[i] != std::uint8_t(kernels::Phase::biofilm))
      continue;
    if (boundary[i]) {
      c[i] = T(1);
      ++report.boundary;
    } else {
      unknown[i] = std::int64_t(particle.size());
      particle.push_back(std::uint32_t(i));
    }
  }
  report.free = particle.size();
  if (particle.empty()) {
    report.converged = true;
    return report;
  }
  const auto weights = laplacian_weights(cells, kernel, buf, dx);
  const auto& pairs = weights.pairs;
  const double D = params.diffusivity;
  const Eigen::Index N = Eigen::Index(particle.size());
  std::vector<double> cc(particle.size()); // c of the unknowns, in double
  for (std::size_t k = 0; k < particle.size(); ++k)
    cc[k] = double(c[particle[k]]);
  auto value = [&](std::uint32_t i) { return unknown[i] < 0 ? double(c[i]) : cc[unknown[i]]; };

  // The Laplacian part of the matrix and its pattern do not change between Newton steps.
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(pairs.size() * 2 + particle.size());
  Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(N);
  for (const auto& p : pairs) {
    const auto ia = unknown[p.a], ib = unknown[p.b];
    if (ia >= 0)
      diagonal(ia) += D * p.w;
    if (ib >= 0)
      diagonal(ib) += D * p.w;
    if (ia >= 0 && ib >= 0) {
      entries.emplace_back(ia, ib, -D * p.w);
      entries.emplace_back(ib, ia, -D * p.w);
    }
  }
  for (Eigen::Index k = 0; k < N; ++k) {
    diagonal(k) += D * weights.bulk[particle[std::size_t(k)]];
    entries.emplace_back(k, k, 0.0); // a slot for the diagonal in the pattern
  }
  Eigen::SparseMatrix<double> A(N, N);
  A.setFromTriplets(entries.begin(), entries.end());
  std::vector<double*> diagonal_slot(particle.size());
  for (Eigen::Index k = 0; k < N; ++k)
    diagonal_slot[std::size_t(k)] = &A.coeffRef(k, k);

  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  // Conjugate gradients with the diagonal (Jacobi) preconditioner: on example 3.3's colony of
  // 24,000 particles it took 298 ms for the whole solve against 506 ms with an incomplete
  // Cholesky factorisation (Morton order, made once) and 1388 ms with one made every Newton
  // step in AMD order, each a build of its own timed by bench/bench_nutrient.cpp in turn within
  // one hour (not one run: rough ratios); LDLT's fill-in took 89 s (docs/nutrient.md).
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper,
                           Eigen::DiagonalPreconditioner<double>>
      cg;
  if (linear == LinearSolver::ldlt)
    ldlt.analyzePattern(A);
  Eigen::VectorXd G(N), delta(N);
  for (report.iterations = 1; report.iterations <= std::uint64_t(params.max_iterations);
       ++report.iterations) {
    // G(c) = D sum_b w_ab (c_b - c_a) - V_a q(c_a), and the diagonal D sum_b w_ab + V_a q'(c_a)
    G.setZero();
    for (const auto& p : pairs) {
      const double flow = D * p.w * (value(p.b) - value(p.a));
      if (unknown[p.a] >= 0)
        G(unknown[p.a]) += flow;
      if (unknown[p.b] >= 0)
        G(unknown[p.b]) -= flow;
    }
    for (std::size_t k = 0; k < particle.size(); ++k) {
      const auto i = particle[k];
      const double V = double(m[i]) / double(rho[i]);
      G(Eigen::Index(k)) +=
          D * weights.bulk[i] * (1 - cc[k]) - V * params.uptake(cc[k], double(X[i]));
      *diagonal_slot[k] = diagonal(Eigen::Index(k)) + V * params.uptake_slope(cc[k], double(X[i]));
    }
    if (linear == LinearSolver::ldlt) {
      ldlt.factorize(A);
      if (ldlt.info() != Eigen::Success)
        throw std::runtime_error("nutrient: the Newton matrix is not positive definite (a part "
                                 "of the biofilm without a boundary particle?)");
      delta = ldlt.solve(G);
    } else {
      // an inexact Newton step: delta to 1e-6 of itself keeps the convergence near quadratic
      cg.setTolerance(1e-6);
      cg.compute(A);
      delta = cg.solve(G);
      report.inner_iterations += std::uint64_t(cg.iterations());
      if (cg.info() != Eigen::Success)
        throw std::runtime_error("nutrient: conjugate gradients did not converge in " +
                                 std::to_string(cg.iterations()) + " iterations");
    }
    double change = 0;
    for (std::size_t k = 0; k < particle.size(); ++k) {
      const double next = std::max(cc[k] + delta(Eigen::Index(k)), 0.0);
      change = std::max(change, std::abs(next - cc[k]));
      cc[k] = next;
    }
    report.error = change;
    if (change < params.tolerance) {
      report.converged = true;
      break;
    }
  }
  for (std::size_t k = 0; k < particle.size(); ++k)
    c[particle[k]] = T(cc[k]);
  report.residual = nutrient_residual(cells, kernel, buf, params, dx);
  if (!report.converged)
    throw std::runtime_error("nutrient: the direct solve did not converge in " +
                             std::to_string(params.max_iterations) + " Newton iterations (change " +
                             std::to_string(report.error) + ")");
  return report;
}

#define BIOSPH_INSTANTIATE(T, D)                                                                   \
  template NutrientSolveReport solve_nutrient_direct(                                              \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      kernels::ParticleBuffer<T, D>&, const NutrientParams&, double, LinearSolver);                \
  template std::size_t mark_nutrient_boundary(                                                     \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      const NutrientBoundaryView<T, D>&, const NutrientParams&, const Domain&, double);            \
  template double nutrient_residual(                                                               \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      kernels::ParticleBuffer<T, D>&, const NutrientParams&, double);
BIOSPH_INSTANTIATE(float, 2)
BIOSPH_INSTANTIATE(float, 3)
BIOSPH_INSTANTIATE(double, 2)
BIOSPH_INSTANTIATE(double, 3)
#undef BIOSPH_INSTANTIATE

} // namespace biosph::physics
