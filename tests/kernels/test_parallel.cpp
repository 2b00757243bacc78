#include "biosph/graph/parallel.hpp"
#include "biosph/kernels/operators.hpp"
#include "support/point_sets.hpp"
#include "support/test_fields.hpp"

#include <doctest/doctest.h>

#include <algorithm>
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
  const auto kernel = SmoothingKernel<T, 3>::from_spacing(dx);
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

TEST_CASE_TEMPLATE("a rebuild split across threads equals the serial rebuild, bit for bit", T,
                   float, double) {
  const T dx = T(0.01);
  auto set = bt::lattice<T, 3>(20, dx, T(3) * dx, T(0.9), true, 23);
  std::shuffle(set.x.begin(), set.x.end(), std::mt19937(3));
  ParticleBuffer<T, 3> serial, parallel;
  bt::fill(serial, set, dx);
  bt::fill(parallel, set, dx);
  for (auto* b : {&serial, &parallel}) // a field of every kind must travel with its particle
    for (std::size_t i = 0; i < b->size(); ++i) {
      b->template span<biosph::test_field::Tensor>(3)[i] = T(i);
      b->template span<field::PhaseTag>()[i] = std::uint8_t(i % 3);
    }
  CellList<T, 3> a(set.grid), b(set.grid);
  a.rebuild(serial);
  biosph::graph::ThreadLimit limit(2);
  b.rebuild(parallel, biosph::graph::parallel_chunks(100)); // many small chunks
  REQUIRE(a.cell_count() == b.cell_count());
  std::size_t stencil_mismatches = 0; // the stencils are built in the same chunks
  for (std::size_t k = 0; k < a.cell_count(); ++k) {
    REQUIRE(a.cell_particles(k) == b.cell_particles(k));
    const auto ra = a.neighbour_ranges(k), rb = b.neighbour_ranges(k);
    REQUIRE(ra.size() == rb.size());
    for (std::size_t q = 0; q < ra.size(); ++q)
      stencil_mismatches +=
          ra[q].begin != rb[q].begin || ra[q].end != rb[q].end || ra[q].shift != rb[q].shift;
  }
  CHECK(stencil_mismatches == 0);
  auto same = [&](auto tag, int comps) {
    for (int c = 0; c < comps; ++c) {
      auto x = serial.template span<decltype(tag)>(c);
      auto y = parallel.template span<decltype(tag)>(c);
      CHECK(std::memcmp(x.data(), y.data(), x.size_bytes()) == 0);
    }
  };
  same(field::Position{}, 3);
  same(field::Mass{}, 1);
  same(biosph::test_field::Tensor{}, 6);
  same(field::PhaseTag{}, 1);
  same(field::Id{}, 1);
  for (std::size_t i = 0; i < parallel.size(); ++i) // ids still name their original particle
    REQUIRE(parallel.template span<biosph::test_field::Tensor>(3)[i] ==
            T(parallel.template span<field::Id>()[i]));
}
