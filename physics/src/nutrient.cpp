// Instantiates the nutrient rate of nutrient.hpp for float/double, 2D/3D (as fluid.cpp).

#include "biosph/physics/nutrient.hpp"

#include <xsimd/xsimd.hpp>

namespace biosph::physics {

template <kernels::Real T, int Dim>
void nutrient_rate(const kernels::CellList<T, Dim>& cells,
                   const kernels::SmoothingKernel<T, Dim>& kernel,
                   const NutrientRateView<T, Dim>& view, const NutrientParams& params, double full,
                   kernels::Backend backend, CellBlock block) {
  NutrientRateEval<T, Dim> eval;
  eval.mass = view.template get<field::Mass>();
  eval.density = view.template get<field::Density>();
  eval.phase = view.template get<field::PhaseTag>();
  eval.c = view.template get<field::NutrientRatio>();
  eval.biomass = view.template get<field::Biomass>();
  eval.boundary = view.template get<field::NutrientBoundary>();
  eval.rate = view.template get<field::NutrientRate>();
  eval.params = params;
  eval.eps = T(0.01) * kernel.h() * kernel.h();
  eval.full = T(full);
  kernels::run_gather_pass<xsimd::default_arch>(cells, kernel, view, eval, backend, block);
}

#define BIOSPH_INSTANTIATE(T, D)                                                                   \
  template void nutrient_rate(                                                                     \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      const NutrientRateView<T, D>&, const NutrientParams&, double, kernels::Backend, CellBlock);
BIOSPH_INSTANTIATE(float, 2)
BIOSPH_INSTANTIATE(float, 3)
BIOSPH_INSTANTIATE(double, 2)
BIOSPH_INSTANTIATE(double, 3)
#undef BIOSPH_INSTANTIATE

} // namespace biosph::physics
