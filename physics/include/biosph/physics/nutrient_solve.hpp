#pragma once
// The quasi-steady nutrient field (MODEL.md sec. 8, temporal homogenisation): c with
// D (lap c)_a = q(c_a) at free biofilm particles and c = 1 at boundary particles.
//
// Multiplied by V_a, Eq. 4 is symmetric: V_a (lap c)_a = sum_b w_ab (c_b - c_a) with
// w_ab = -2 V_a V_b F_ab r^2 / (r^2 + eps) = w_ba >= 0 (F = W'(r)/r <= 0), so the steady
// equations are G(c) = D sum_b w_ab (c_b - c_a) - V_a q(c_a) = 0, the same field that explicit
// steps of dc/dt = D lap c - q reach. The direct solve takes Newton steps
// (D L + diag(V_a q'(c_a))) delta = G(c), c += delta, on the weighted graph Laplacian L of the
// biofilm particles; that matrix is symmetric positive definite (q' >= 0, and every connected
// part of the body holds a boundary particle), so a sparse Cholesky (SimplicialLDLT) or
// conjugate gradients solve it. graph/nutrient_solve.hpp adds the pseudo-time solve on
// graph::Loop and chooses between them by NutrientParams::solver.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/discretisation.hpp"
#include "biosph/physics/nutrient.hpp"

#include <cstdint>
#include <memory>

namespace biosph::physics {

/// What a quasi-steady solve did.
struct NutrientSolveReport {
  std::uint64_t iterations = 0;       ///< Newton iterations, or pseudo-time steps
  std::uint64_t inner_iterations = 0; ///< conjugate-gradient iterations in all (direct, cg)
  double error = 0;                   ///< the field's estimated error when it stopped [C/C_f]
  double residual = 0; ///< max |D lap c - q(c)| over free particles / max q(1) (nutrient_residual)
  std::size_t free = 0, boundary = 0; ///< biofilm particles solved for, and held at c = 1
  bool converged = false;
};

/// The linear solver of the Newton steps: conjugate gradients with the Jacobi preconditioner
/// (the default), or a sparse LDLT factorisation (bench/bench_nutrient.cpp measures both).
enum class LinearSolver { ldlt, cg };

/// Sets NutrientBoundary: 1 at biofilm particles with fluid in their support (the
/// fluid_interface flag the wall extrapolation sets) or on the free surface (params.surface,
/// alpha radius params.alpha dx), else 0. Returns how many. `cells` current for buf's order.
template <kernels::Real T, int Dim>
using NutrientBoundaryView =
    kernels::View<T, Dim, kernels::In<field::Position>, kernels::In<field::Mass>,
                  kernels::In<field::Density>, kernels::In<field::PhaseTag>,
                  kernels::In<field::Flags>, kernels::Out<field::NutrientBoundary>>;
template <kernels::Real T, int Dim>
std::size_t mark_nutrient_boundary(const kernels::CellList<T, Dim>& cells,
                                   const kernels::SmoothingKernel<T, Dim>& kernel,
                                   const NutrientBoundaryView<T, Dim>& view,
                                   const NutrientParams& params, const Domain& domain, double dx);

/// The boundary marked again whenever the particles were re-sorted (a body that moves or grows
/// changes its surface slowly; a sort every few tens of steps follows it closely enough).
template <kernels::Real T, int Dim>
struct NutrientBoundaryStage {
  using view_type = NutrientBoundaryView<T, Dim>;
  static constexpr const char* name = "nutrient_boundary";
  static constexpr Granularity granularity = Granularity::whole;
  kernels::SmoothingKernel<T, Dim> kernel;
  NutrientParams params;
  Domain domain;
  double dx = 0;
  std::shared_ptr<std::uint64_t> marked_for = std::make_shared<std::uint64_t>(0); ///< table_id
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock, const StepInfo&) const {
    if (*marked_for == cells.table_id())
      return;
    mark_nutrient_boundary(cells, kernel, v, params, domain, dx);
    *marked_for = cells.table_id();
  }
};

/// Solves for c in place on buf's NutrientRatio (boundary particles set to 1, the rest
/// starting from the values there); dx is the lattice spacing of full_support_weight. `cells` must
/// be current for buf's order. Throws std::runtime_error if it does not converge within
/// params.max_iterations Newton steps.
template <kernels::Real T, int Dim>
NutrientSolveReport solve_nutrient_direct(const kernels::CellList<T, Dim>& cells,
                                          const kernels::SmoothingKernel<T, Dim>& kernel,
                                          kernels::ParticleBuffer<T, Dim>& buf,
                                          const NutrientParams& params, double dx,
                                          LinearSolver linear = LinearSolver::cg);

/// max over free biofilm particles of |D (lap c)_a - q(c_a)|, over the largest q(1) there (the
/// uptake at the bulk value): 0 at the exact discrete steady state. Also writes NutrientRate.
template <kernels::Real T, int Dim>
double nutrient_residual(const kernels::CellList<T, Dim>& cells,
                         const kernels::SmoothingKernel<T, Dim>& kernel,
                         kernels::ParticleBuffer<T, Dim>& buf, const NutrientParams& params,
                         double dx);

} // namespace biosph::physics
