#pragma once
// The quasi-steady nutrient field (MODEL.md sec. 8): the boundary marked, then c solved by the
// direct sparse solve (physics/nutrient_solve.hpp) or by explicit pseudo-time steps of
// dc/dt = D lap c - q(c) (Eq. 17) at the Eq. 41 step, a graph::Loop whose residual rule stops
// it once the field's estimated error is below the tolerance.
//
// The error estimate of the pseudo-time steps: the iteration contracts the error by a factor
// rho per step once its slowest mode dominates, so with the step's change d_k = max |c_k+1 - c_k|
// the distance to the fixed point is about d_k / (1 - rho), rho = (d_k / d_k-m)^(1/m) measured
// over the last m = 20 steps (a geometric series; Saad, "Iterative methods for sparse linear
// systems", sec. 4.2).

#include "biosph/graph/parallel.hpp"
#include "biosph/graph/scheduler.hpp"
#include "biosph/physics/nutrient_solve.hpp"

#include <cmath>
#include <deque>
#include <stdexcept>
#include <string>

namespace biosph::graph {

/// Explicit pseudo-time steps to the quasi-steady c (boundary already marked), in parallel
/// cell blocks. Throws std::runtime_error if params.max_iterations steps do not converge.
template <kernels::Real T, int Dim>
physics::NutrientSolveReport solve_nutrient_pseudo_time(
    const kernels::CellList<T, Dim>& cells, const kernels::SmoothingKernel<T, Dim>& kernel,
    kernels::ParticleBuffer<T, Dim>& buf, const physics::NutrientParams& params, double dx) {
  namespace fld = physics::field;
  cells.check(buf.generation());
  const auto view = physics::make_view<physics::NutrientRateView<T, Dim>>(buf);
  const auto state = physics::make_view<typename physics::NutrientState<T, Dim>::view_type>(buf);
  const physics::NutrientState<T, Dim> hold{params};
  hold.apply(state, 0, buf.size()); // c = 1 at the boundary, c >= 0
  const double h = double(kernel.h());
  const double dt = 0.125 * h * h / params.diffusivity; // Eq. 41
  const double full = physics::full_support_weight(kernel, dx);
  const T* rate = view.template get<fld::NutrientRate>();
  T* c = state.template get<fld::NutrientRatio>();

  constexpr std::uint64_t window = 20;
  std::deque<double> changes; // d_k of the last window + 1 steps
  physics::NutrientSolveReport report;
  Loop loop(
      "nutrient_pseudo_time",
      [&](LoopState& s, double) {
        for_each_cell_block(cells.cell_count(), [&](kernels::CellBlock block) {
          physics::nutrient_rate(cells, kernel, view, params, full, kernels::Backend::simd, block);
        });
        const double change = parallel_max<double>(buf.size(), [&](std::size_t b, std::size_t e) {
          double d = 0;
          for (std::size_t i = b; i < e; ++i) {
            const T before = c[i];
            c[i] = std::max(T(c[i] + T(dt) * rate[i]), T(0));
            d = std::max(d, std::abs(double(c[i] - before)));
          }
          return d;
        });
        changes.push_back(change);
        if (changes.size() > window + 1)
          changes.pop_front();
        s.residual = std::numeric_limits<double>::infinity();
        if (change == 0)
          s.residual = 0;
        else if (changes.size() == window + 1 && changes.front() > 0) {
          const double rho = std::pow(change / changes.front(), 1.0 / double(window));
          if (rho < 1)
            s.residual = change / (1 - rho);
        }
        return dt;
      },
      StopRule{.max_steps = std::uint64_t(params.max_iterations),
               .residual_tolerance = params.tolerance});
  const StopReason why = loop.run();
  report.iterations = loop.state().step;
  report.error = loop.state().residual;
  report.converged = why == StopReason::converged;
  hold.apply(state, 0, buf.size());
  report.residual = physics::nutrient_residual(cells, kernel, buf, params, dx);
  const auto phase = buf.template span<fld::PhaseTag>();
  const auto boundary = buf.template span<fld::NutrientBoundary>();
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (phase[i] == std::uint8_t(kernels::Phase::biofilm))
      ++(boundary[i] ? report.boundary : report.free);
  if (!report.converged)
    throw std::runtime_error("nutrient: the pseudo-time solve did not converge in " +
                             std::to_string(params.max_iterations) + " steps (error estimate " +
                             std::to_string(report.error) + ")");
  return report;
}

/// The quasi-steady c on buf: boundary marked (physics::mark_nutrient_boundary), then solved
/// by params.solver. `cells` must be current for buf's order.
template <kernels::Real T, int Dim>
physics::NutrientSolveReport solve_quasi_steady_nutrient(
    const kernels::CellList<T, Dim>& cells, const kernels::SmoothingKernel<T, Dim>& kernel,
    kernels::ParticleBuffer<T, Dim>& buf, const physics::NutrientParams& params,
    const physics::Domain& domain, double dx) {
  physics::mark_nutrient_boundary(cells, kernel,
                                  physics::make_view<physics::NutrientBoundaryView<T, Dim>>(buf),
                                  params, domain, dx);
  if (params.solver == physics::NutrientSolver::direct)
    return physics::solve_nutrient_direct(cells, kernel, buf, params, dx);
  return solve_nutrient_pseudo_time(cells, kernel, buf, params, dx);
}

} // namespace biosph::graph
