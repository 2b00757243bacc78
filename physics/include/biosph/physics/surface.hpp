#pragma once
// The free surface of a particle body (MODEL.md sec. 8: a biofilm without a resolved fluid takes
// the bulk nutrient value there). Two detectors, compared in docs/nutrient.md:
//
// - neighbours (the default; Marrone et al. 2010, "Fast free-surface detection and level-set
//   function definition in SPH solvers", J. Comput. Phys. 229): the smallest eigenvalue lambda of
//   M_a = -sum_b V_b F_ab r_ab (x) r_ab (the identity inside a full support) marks particles with
//   lambda <= 0.2 as surface and lambda > 0.75 as inside; between, the outward normal
//   n = nu / |nu|, nu = -M_a^-1 sum_b V_b grad_a W_ab, sets the point T = x_a + h n, and a is on
//   the surface if no neighbour lies in the "umbrella": |x_b - x_a| >= sqrt(2) h and
//   |x_b - T| < h, or |x_b - x_a| < sqrt(2) h and |n.(x_b - T)| + |x_b - T - n (n.(x_b - T))| < h.
// - alpha_shape (the paper's way): the particles on the boundary of the alpha shape of the point
//   set (CGAL's Alpha_shape_2/3, REGULARIZED mode, alpha = (alpha_dx dx)^2).
//
// Every particle fills space: biofilm, walls (the substratum is no surface) and fluid (a
// biofilm in a resolved fluid meets it at the interface, which the fluid_interface flag marks).
// Only biofilm particles are classified. Periodic axes wrap (the cell list's images; the alpha
// shape gets image copies of the particles within its reach of each periodic face).

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/discretisation.hpp"

#include <cstdint>
#include <type_traits>
#include <vector>

namespace biosph::physics {

/// Calls f(a, b, r_ab, r2) for every pair of particles a, b (a != b) of a cell list's particles
/// closer than `reach` (nearest image along periodic axes), in the cell list's order: a scalar
/// loop for set-up work (the surface, the nutrient matrix), not for a step's pair passes.
template <kernels::Real T, int Dim, class F>
void for_each_neighbour_pair(const kernels::CellList<T, Dim>& cells,
                             const std::type_identity_t<kernels::PositionArrays<T, Dim>>& x,
                             T reach, F&& f) {
  const T reach2 = reach * reach;
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    const auto [first, last] = cells.cell_particles(k);
    for (const auto& range : cells.neighbour_ranges(k))
      for (std::uint32_t a = first; a < last; ++a)
        for (std::uint32_t b = range.begin; b < range.end; ++b) {
          if (a == b)
            continue;
          std::array<T, Dim> r;
          T r2 = 0;
          for (int d = 0; d < Dim; ++d) {
            r[d] = x[d][a] - (x[d][b] + range.shift[d]);
            r2 += r[d] * r[d];
          }
          if (r2 < reach2)
            f(std::size_t(a), std::size_t(b), r, r2);
        }
  }
}

/// What the detectors read of the particles: a buffer's or a view's arrays.
template <kernels::Real T, int Dim>
struct BodyArrays {
  std::size_t size = 0;
  std::uint64_t generation = 0; ///< of the order the arrays are in (the cell list's check)
  kernels::PositionArrays<T, Dim> x{};
  const T* mass = nullptr;
  const T* density = nullptr;
  const std::uint8_t* phase = nullptr;
};
/// The arrays of a kernels::View (or anything with get/get_all/size/generation) that holds
/// position, mass, density and phase.
template <class V>
auto body_arrays(const V& v) {
  namespace f = kernels::field;
  BodyArrays<typename V::real_type, V::dim> b;
  b.size = v.size();
  b.generation = v.generation();
  b.x = v.template get_all<f::Position>();
  b.mass = v.template get<f::Mass>();
  b.density = v.template get<f::Density>();
  b.phase = v.template get<f::PhaseTag>();
  return b;
}

/// 1 for each biofilm particle on the free surface, else 0, by the neighbour detector.
/// `cells` must be current for the arrays' order; its cutoff at least the kernel's support.
template <kernels::Real T, int Dim>
std::vector<std::uint8_t> free_surface_by_neighbours(const kernels::CellList<T, Dim>& cells,
                                                     const kernels::SmoothingKernel<T, Dim>& kernel,
                                                     const BodyArrays<T, Dim>& body);

/// The same by the alpha shape of every particle, alpha radius `radius` [m]. The domain's
/// periodic axes wrap.
template <kernels::Real T, int Dim>
std::vector<std::uint8_t> free_surface_by_alpha_shape(const BodyArrays<T, Dim>& body, double radius,
                                                      const Domain& domain);

} // namespace biosph::physics
