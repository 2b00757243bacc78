// The neighbour-based free-surface detector of surface.hpp (Marrone et al. 2010).

#include "biosph/physics/surface.hpp"

#include <Eigen/Dense>

#include <cmath>

namespace biosph::physics {

template <kernels::Real T, int Dim>
std::vector<std::uint8_t> free_surface_by_neighbours(const kernels::CellList<T, Dim>& cells,
                                                     const kernels::SmoothingKernel<T, Dim>& kernel,
                                                     const BodyArrays<T, Dim>& body) {
  const std::size_t n = body.size;
  cells.check(body.generation);
  if (cells.cutoff() < kernel.support())
    throw std::invalid_argument("free surface: the cell list's cutoff is below the support");
  const auto& x = body.x;
  const T* m = body.mass;
  const T* rho = body.density;
  auto is_biofilm = [&](std::size_t i) {
    return body.phase[i] == std::uint8_t(kernels::Phase::biofilm);
  };

  using Mat = Eigen::Matrix<double, Dim, Dim>;
  using Vec = Eigen::Matrix<double, Dim, 1>;
  std::vector<Mat> M(n, Mat::Zero());
  std::vector<Vec> grad(n, Vec::Zero()); // sum_b V_b grad_a W_ab
  for_each_neighbour_pair(cells, x, kernel.support(),
                          [&](std::size_t a, std::size_t b, const std::array<T, Dim>& r, T r2) {
                            if (!is_biofilm(a))
                              return;
                            const double F = double(kernel(r2).f) * double(m[b]) / double(rho[b]);
                            for (int i = 0; i < Dim; ++i) {
                              grad[a](i) += F * double(r[i]);
                              for (int j = 0; j < Dim; ++j)
                                M[a](i, j) -= F * double(r[i]) * double(r[j]);
                            }
                          });

  const double h = double(kernel.h());
  std::vector<std::uint8_t> surface(n, 0);
  std::vector<Vec> normal(n, Vec::Zero());
  std::vector<std::uint8_t> scan(n, 0); // lambda in (0.2, 0.75]: decided by the umbrella
  for (std::size_t a = 0; a < n; ++a) {
    if (!is_biofilm(a))
      continue;
    const Eigen::SelfAdjointEigenSolver<Mat> eig(M[a], Eigen::EigenvaluesOnly);
    const double lambda = eig.eigenvalues()(0);
    if (lambda <= 0.2) {
      surface[a] = 1;
    } else if (lambda <= 0.75) {
      const Vec nu = -M[a].inverse() * grad[a];
      const double len = nu.norm();
      if (len > 0) {
        normal[a] = nu / len;
        scan[a] = 1;
        surface[a] = 1; // until a neighbour is found in the umbrella
      }
    }
  }
  const double sqrt2h = std::sqrt(2.0) * h;
  for_each_neighbour_pair(cells, x, kernel.support(),
                          [&](std::size_t a, std::size_t, const std::array<T, Dim>& r, T r2) {
                            if (!scan[a] || !surface[a])
                              return;
                            Vec y; // x_b - T, T = x_a + h n
                            for (int d = 0; d < Dim; ++d)
                              y(d) = -double(r[d]) - h * normal[a](d);
                            const double along = normal[a].dot(y);
                            const bool covered =
                                std::sqrt(double(r2)) >= sqrt2h
                                    ? y.norm() < h
                                    : std::abs(along) + (y - along * normal[a]).norm() < h;
                            if (covered)
                              surface[a] = 0;
                          });
  return surface;
}

#define BIOSPH_INSTANTIATE(T, D)                                                                   \
  template std::vector<std::uint8_t> free_surface_by_neighbours(                                   \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      const BodyArrays<T, D>&);
BIOSPH_INSTANTIATE(float, 2)
BIOSPH_INSTANTIATE(float, 3)
BIOSPH_INSTANTIATE(double, 2)
BIOSPH_INSTANTIATE(double, 3)
#undef BIOSPH_INSTANTIATE

} // namespace biosph::physics
