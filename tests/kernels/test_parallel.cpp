#include "biosph/graph/parallel.hpp"
#include "biosph/kernels/operators.hpp"
#include "support/point_sets.hpp"

#include <doctest/doctest.h>

#include <cstring>
#include <random>

using namespace biosph::kernels;
namespace bt = biosph::test;

namespace {
template <class T>
std::vector<T> density_with_threads(std::size_t threads, std::size_t grain) {
  const T dx = T(0.01);
  auto set = bt::lattice<T, 3>(16, dx, T(3) * dx, T(0.7), false, 17);
  ParticleBuffer<T, 3> buf;
  bt::fill(buf, set, dx);
  CellList<T, 3> cells(set.grid);
  cells.rebuild(buf);
  const auto kernel = CubicSpline<T, 3>::from_spacing(dx);
  auto view = buf.template view<In<field::Position>, In<field::Mass>, Out<field::Density>>();
  biosph::graph::ThreadLimit limit(threads);
  REQUIRE(biosph::graph::ThreadLimit::active() == threads);
  biosph::graph::for_each_cell_block(
      cells.cell_count(),
      [&](CellBlock block) { summation_density(cells, kernel, view, Backend::simd, block); },
      grain);
  auto rho = buf.template span<field::Density>();
  return {rho.begin(), rho.end()};
}
} // namespace

TEST_CASE_TEMPLATE("1 thread == 2 threads, bit for bit, for any block size", T, float, double) {
  const auto one = density_with_threads<T>(1, 64);
  for (std::size_t grain : {1, 7, 64}) {
    const auto two = density_with_threads<T>(2, grain);
    REQUIRE(one.size() == two.size());
    CHECK(std::memcmp(one.data(), two.data(), one.size() * sizeof(T)) == 0);
  }
}

TEST_CASE("parallel max equals the serial max") {
  std::vector<double> v(100000);
  std::mt19937 rng(2);
  for (auto& x : v)
    x = std::uniform_real_distribution<double>(-5, 5)(rng);
  const double serial = *std::max_element(v.begin(), v.end());
  biosph::graph::ThreadLimit limit(2);
  const double par = biosph::graph::parallel_max<double>(
      v.size(),
      [&](std::size_t b, std::size_t e) { return *std::max_element(v.begin() + b, v.begin() + e); },
      1000);
  CHECK(par == serial);
}
