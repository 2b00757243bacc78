// Instantiates the solid passes of solid.hpp for float/double, 2D/3D (as fluid.cpp does), and
// the per-particle eigen-decomposition of the artificial stress.

#include "biosph/physics/solid.hpp"

#include <Eigen/Eigenvalues>
#include <xsimd/xsimd.hpp>

namespace biosph::physics {

namespace {
using Arch = xsimd::default_arch;
} // namespace

template <kernels::Real T, int Dim>
std::array<T, Dim == 3 ? 6 : 3> artificial_stress_of(const std::array<T, Dim == 3 ? 6 : 3>& s,
                                                     T epsilon) {
  using Mat = Eigen::Matrix<T, Dim, Dim>;
  Mat m;
  for (int i = 0; i < Dim; ++i)
    for (int j = 0; j < Dim; ++j)
      m(i, j) = s[fld::symmetric_index(i, j, Dim)];
  // Closed form for 2x2/3x3 (MODEL.md sec. 5): no iteration, the same cost for every particle.
  Eigen::SelfAdjointEigenSolver<Mat> eig;
  eig.computeDirect(m);
  Eigen::Matrix<T, Dim, 1> r_principal;
  for (int i = 0; i < Dim; ++i) {
    const T lambda = eig.eigenvalues()(i);
    r_principal(i) = lambda > T(0) ? -epsilon * lambda : T(0); // tension only (Eq. 33)
  }
  const Mat q = eig.eigenvectors();
  const Mat r = q * r_principal.asDiagonal() * q.transpose();
  std::array<T, Dim == 3 ? 6 : 3> out;
  for (int i = 0; i < Dim; ++i)
    for (int j = i; j < Dim; ++j)
      out[fld::symmetric_index(i, j, Dim)] = r(i, j);
  return out;
}

template <kernels::Real T, int Dim>
void solid_rates(const kernels::CellList<T, Dim>& cells,
                 const kernels::SmoothingKernel<T, Dim>& kernel, const SolidRatesView<T, Dim>& view,
                 double wall_rest_density, bool correct_gradient, kernels::Backend backend,
                 CellBlock block) {
  if (!(wall_rest_density > 0))
    throw std::invalid_argument("solid rates: wall rest density must be > 0");
  SolidRates<T, Dim> eval;
  eval.velocity = view.template get_all<fld::Velocity>();
  eval.mass = view.template get<fld::Mass>();
  eval.density = view.template get<fld::Density>();
  eval.phase = view.template get<fld::PhaseTag>();
  eval.gradient = view.template get_all<fld::VelocityGradient>();
  eval.correction = view.template get_all<fld::GradientCorrection>();
  eval.density_rate = view.template get<fld::DensityRate>();
  eval.wall_rest_density = T(wall_rest_density);
  eval.correct_gradient = correct_gradient;
  kernels::run_gather_pass<Arch>(cells, kernel, view, eval, backend, block);
}

template <kernels::Real T, int Dim>
void solid_momentum(const kernels::CellList<T, Dim>& cells,
                    const kernels::SmoothingKernel<T, Dim>& kernel,
                    const SolidMomentumView<T, Dim>& view, const SolidParams& solid, T dx,
                    double wall_rest_density, kernels::Backend backend, CellBlock block) {
  solid.validate();
  if (!(dx > T(0)))
    throw std::invalid_argument("solid momentum: dx must be > 0");
  if (!(wall_rest_density > 0))
    throw std::invalid_argument("solid momentum: wall rest density must be > 0");
  SolidMomentum<T, Dim> eval;
  eval.mass = view.template get<fld::Mass>();
  eval.density = view.template get<fld::Density>();
  eval.velocity = view.template get_all<fld::Velocity>();
  constexpr int n = SolidMomentum<T, Dim>::in_plane;
  eval.stress_term = view.template get_all<fld::StressTerm>();
  for (int c = 0; c < n; ++c)
    eval.artificial[c] = view.template get<fld::ArtificialStress>(c);
  eval.phase = view.template get<fld::PhaseTag>();
  eval.acceleration = view.template get_all<fld::Acceleration>();
  eval.h = kernel.h();
  eval.eps = T(0.01) * kernel.h() * kernel.h();
  eval.alpha_c = T(solid.alpha * solid.sound_speed(Dim));
  eval.beta = T(solid.beta);
  eval.inv_w_dx = T(1) / kernel.value(dx);
  eval.exponent = solid.stress_exponent;
  eval.use_artificial_stress = solid.artificial_stress;
  eval.wall_rest_density = T(wall_rest_density);
  kernels::run_gather_pass<Arch>(cells, kernel, view, eval, backend, block);
}

template <kernels::Real T, int Dim>
void solid_wall_stress(const kernels::CellList<T, Dim>& cells,
                       const kernels::SmoothingKernel<T, Dim>& kernel,
                       const SolidWallStressView<T, Dim>& view, double rho0,
                       const std::type_identity_t<std::array<T, Dim>>& g,
                       const PressureReference<Dim>& reference, kernels::Backend backend,
                       CellBlock block) {
  if (!(rho0 > 0))
    throw std::invalid_argument("solid wall stress: rest density must be > 0");
  SolidWallStress<T, Dim> eval;
  eval.density = view.template get<fld::Density>();
  eval.pressure = view.template get<fld::Pressure>();
  for (int c = 0; c < SolidWallStress<T, Dim>::in_plane; ++c)
    eval.stress[c] = view.template get<fld::Stress>(c);
  eval.phase = view.template get<fld::PhaseTag>();
  eval.stress_term = view.template get_all<fld::StressTerm>();
  eval.g = g;
  eval.inv_rho0_sq = T(1 / (rho0 * rho0));
  const auto g_h = reference.gravity();
  for (int d = 0; d < Dim; ++d)
    eval.split_weight[d] = T(reference.density() * g_h[d]);
  kernels::run_gather_pass<Arch>(cells, kernel, view, eval, backend, block);
}

// Explicit instantiations: float/double x 2D/3D.
template std::array<float, 3> artificial_stress_of<float, 2>(const std::array<float, 3>&, float);
template std::array<float, 6> artificial_stress_of<float, 3>(const std::array<float, 6>&, float);
template std::array<double, 3> artificial_stress_of<double, 2>(const std::array<double, 3>&,
                                                               double);
template std::array<double, 6> artificial_stress_of<double, 3>(const std::array<double, 6>&,
                                                               double);
template void solid_rates(const kernels::CellList<float, 2>&,
                          const kernels::SmoothingKernel<float, 2>&,
                          const SolidRatesView<float, 2>&, double, bool, kernels::Backend,
                          CellBlock);
template void solid_rates(const kernels::CellList<float, 3>&,
                          const kernels::SmoothingKernel<float, 3>&,
                          const SolidRatesView<float, 3>&, double, bool, kernels::Backend,
                          CellBlock);
template void solid_rates(const kernels::CellList<double, 2>&,
                          const kernels::SmoothingKernel<double, 2>&,
                          const SolidRatesView<double, 2>&, double, bool, kernels::Backend,
                          CellBlock);
template void solid_rates(const kernels::CellList<double, 3>&,
                          const kernels::SmoothingKernel<double, 3>&,
                          const SolidRatesView<double, 3>&, double, bool, kernels::Backend,
                          CellBlock);
template void solid_momentum(const kernels::CellList<float, 2>&,
                             const kernels::SmoothingKernel<float, 2>&,
                             const SolidMomentumView<float, 2>&, const SolidParams&, float, double,
                             kernels::Backend, CellBlock);
template void solid_momentum(const kernels::CellList<float, 3>&,
                             const kernels::SmoothingKernel<float, 3>&,
                             const SolidMomentumView<float, 3>&, const SolidParams&, float, double,
                             kernels::Backend, CellBlock);
template void solid_momentum(const kernels::CellList<double, 2>&,
                             const kernels::SmoothingKernel<double, 2>&,
                             const SolidMomentumView<double, 2>&, const SolidParams&, double,
                             double, kernels::Backend, CellBlock);
template void solid_momentum(const kernels::CellList<double, 3>&,
                             const kernels::SmoothingKernel<double, 3>&,
                             const SolidMomentumView<double, 3>&, const SolidParams&, double,
                             double, kernels::Backend, CellBlock);

template void solid_wall_stress(const kernels::CellList<float, 2>&,
                                const kernels::SmoothingKernel<float, 2>&,
                                const SolidWallStressView<float, 2>&, double,
                                const std::array<float, 2>&, const PressureReference<2>&,
                                kernels::Backend, CellBlock);
template void solid_wall_stress(const kernels::CellList<float, 3>&,
                                const kernels::SmoothingKernel<float, 3>&,
                                const SolidWallStressView<float, 3>&, double,
                                const std::array<float, 3>&, const PressureReference<3>&,
                                kernels::Backend, CellBlock);
template void solid_wall_stress(const kernels::CellList<double, 2>&,
                                const kernels::SmoothingKernel<double, 2>&,
                                const SolidWallStressView<double, 2>&, double,
                                const std::array<double, 2>&, const PressureReference<2>&,
                                kernels::Backend, CellBlock);
template void solid_wall_stress(const kernels::CellList<double, 3>&,
                                const kernels::SmoothingKernel<double, 3>&,
                                const SolidWallStressView<double, 3>&, double,
                                const std::array<double, 3>&, const PressureReference<3>&,
                                kernels::Backend, CellBlock);
} // namespace biosph::physics
