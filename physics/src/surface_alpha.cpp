// The alpha-shape free-surface detector of surface.hpp (the paper's way), on CGAL's
// Alpha_shape_2/3 (Debian's libcgal-dev). The only file that includes CGAL.

#include "biosph/physics/surface.hpp"

#include <CGAL/Alpha_shape_2.h>
#include <CGAL/Alpha_shape_3.h>
#include <CGAL/Alpha_shape_cell_base_3.h>
#include <CGAL/Alpha_shape_face_base_2.h>
#include <CGAL/Alpha_shape_vertex_base_2.h>
#include <CGAL/Alpha_shape_vertex_base_3.h>
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <iterator>
#include <utility>

namespace biosph::physics {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;

// A point's info is the particle it stands for (an image copy names its original).
template <int Dim>
struct Shapes;

template <>
struct Shapes<2> {
  using Vb =
      CGAL::Alpha_shape_vertex_base_2<K,
                                      CGAL::Triangulation_vertex_base_with_info_2<std::size_t, K>>;
  using Fb = CGAL::Alpha_shape_face_base_2<K>;
  using Dt = CGAL::Delaunay_triangulation_2<K, CGAL::Triangulation_data_structure_2<Vb, Fb>>;
  using Shape = CGAL::Alpha_shape_2<Dt>;
  using Point = K::Point_2;
  static Point point(const std::array<double, 3>& x) { return {x[0], x[1]}; }

  /// Marks the particles of the shape's regular edges.
  static void mark(std::vector<std::pair<Point, std::size_t>>& points, double alpha,
                   std::vector<std::uint8_t>& on_boundary) {
    Dt dt(points.begin(), points.end());
    Shape shape(dt, alpha, Shape::REGULARIZED);
    for (auto e = shape.alpha_shape_edges_begin(); e != shape.alpha_shape_edges_end(); ++e) {
      const auto face = e->first;
      const int i = e->second;
      on_boundary[face->vertex(face->cw(i))->info()] = 1;
      on_boundary[face->vertex(face->ccw(i))->info()] = 1;
    }
  }
};

template <>
struct Shapes<3> {
  using Vb =
      CGAL::Alpha_shape_vertex_base_3<K,
                                      CGAL::Triangulation_vertex_base_with_info_3<std::size_t, K>>;
  using Cb = CGAL::Alpha_shape_cell_base_3<K>;
  using Dt = CGAL::Delaunay_triangulation_3<K, CGAL::Triangulation_data_structure_3<Vb, Cb>>;
  using Shape = CGAL::Alpha_shape_3<Dt>;
  using Point = K::Point_3;
  static Point point(const std::array<double, 3>& x) { return {x[0], x[1], x[2]}; }

  /// Marks the particles of the shape's regular facets.
  static void mark(std::vector<std::pair<Point, std::size_t>>& points, double alpha,
                   std::vector<std::uint8_t>& on_boundary) {
    Dt dt(points.begin(), points.end());
    Shape shape(dt, alpha, Shape::REGULARIZED);
    std::vector<typename Shape::Facet> facets;
    shape.get_alpha_shape_facets(std::back_inserter(facets), Shape::REGULAR);
    for (const auto& [cell, index] : facets)
      for (int k = 1; k < 4; ++k)
        on_boundary[cell->vertex((index + k) % 4)->info()] = 1;
  }
};

} // namespace

template <kernels::Real T, int Dim>
std::vector<std::uint8_t> free_surface_by_alpha_shape(const BodyArrays<T, Dim>& body, double radius,
                                                      const Domain& domain) {
  if (!(radius > 0))
    throw std::invalid_argument("free surface: the alpha radius must be > 0");
  const std::size_t n = body.size;
  using S = Shapes<Dim>;
  std::vector<std::pair<typename S::Point, std::size_t>> points;
  points.reserve(n);
  // every particle, and on a periodic axis the images of those within 2 radius of a face (a
  // face's neighbourhood then looks as it does across the period)
  const double reach = 2 * radius;
  for (std::size_t i = 0; i < n; ++i) {
    std::array<double, 3> x{};
    for (int d = 0; d < Dim; ++d)
      x[std::size_t(d)] = double(body.x[d][i]);
    std::vector<std::array<double, 3>> images{x};
    for (int d = 0; d < Dim; ++d) {
      if (!domain.periodic[std::size_t(d)])
        continue;
      const double L = domain.length(d);
      const std::size_t count = images.size();
      for (std::size_t k = 0; k < count; ++k) {
        auto y = images[k];
        if (y[std::size_t(d)] - domain.lower[std::size_t(d)] < reach)
          y[std::size_t(d)] += L;
        else if (domain.upper[std::size_t(d)] - y[std::size_t(d)] < reach)
          y[std::size_t(d)] -= L;
        else
          continue;
        images.push_back(y);
      }
    }
    for (std::size_t k = 0; k < images.size(); ++k)
      points.emplace_back(S::point(images[k]), k == 0 ? i : n + i); // n + i: an image of i
  }
  std::vector<std::uint8_t> on_boundary(2 * n, 0);
  S::mark(points, radius * radius, on_boundary);
  std::vector<std::uint8_t> surface(n, 0);
  for (std::size_t i = 0; i < n; ++i)
    surface[i] = body.phase[i] == std::uint8_t(kernels::Phase::biofilm) && on_boundary[i];
  return surface;
}

#define BIOSPH_INSTANTIATE(T, D)                                                                   \
  template std::vector<std::uint8_t> free_surface_by_alpha_shape(const BodyArrays<T, D>&, double,  \
                                                                 const Domain&);
BIOSPH_INSTANTIATE(float, 2)
BIOSPH_INSTANTIATE(float, 3)
BIOSPH_INSTANTIATE(double, 2)
BIOSPH_INSTANTIATE(double, 3)
#undef BIOSPH_INSTANTIATE

} // namespace biosph::physics
