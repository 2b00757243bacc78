#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/morton.hpp"
#include "support/point_sets.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <tuple>
#include <vector>

using namespace biosph::kernels;
using biosph::test::PointSet;

namespace {

// A neighbour pair: (a, b, periodic image of b as an integer per axis), with r < cutoff.
template <int Dim>
using Neighbour = std::tuple<std::uint32_t, std::uint32_t, std::array<int, Dim>>;

// r^2 of the pair (a, image img of b), computed the same way for the oracle and the cell list,
// so pairs at exactly the cutoff (a lattice has many) are classified alike.
template <class T, int Dim>
double distance2(const ParticleBuffer<T, Dim>& buf, const GridSpec<T, Dim>& g, std::size_t a,
                 std::size_t b, const std::type_identity_t<std::array<int, Dim>>& img) {
  double r2 = 0;
  for (int d = 0; d < Dim; ++d) {
    const double len = double(g.upper[d]) - double(g.lower[d]);
    const double dx = double(buf.template span<field::Position>(d)[a]) -
                      (double(buf.template span<field::Position>(d)[b]) + img[d] * len);
    r2 += dx * dx;
  }
  return r2;
}

template <class T, int Dim>
std::vector<Neighbour<Dim>> brute_force(const ParticleBuffer<T, Dim>& buf,
                                        const GridSpec<T, Dim>& g) {
  std::vector<Neighbour<Dim>> out;
  const std::size_t n = buf.size();
  // Positions are wrapped into the box, so |x_a - x_b| < L per axis, and L >= cutoff: only the
  // images -1, 0, +1 of b can be within the cutoff.
  const int images = 1;
  const int span = 2 * images + 1;
  const int combos = int(std::pow(span, Dim));
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = 0; b < n; ++b)
      for (int c = 0; c < combos; ++c) {
        std::array<int, Dim> img{};
        bool ok = true;
        for (int d = 0, rest = c; d < Dim; ++d, rest /= span) {
          img[d] = rest % span - images;
          if (img[d] != 0 && !g.periodic[d])
            ok = false;
        }
        if (ok && distance2(buf, g, a, b, img) < double(g.cutoff) * double(g.cutoff))
          out.emplace_back(std::uint32_t(a), std::uint32_t(b), img);
      }
  std::sort(out.begin(), out.end());
  return out;
}

template <class T, int Dim>
std::vector<Neighbour<Dim>> from_cells(const CellList<T, Dim>& cells,
                                       const ParticleBuffer<T, Dim>& buf) {
  std::vector<Neighbour<Dim>> out;
  const auto& g = cells.spec();
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    const auto ranges = cells.neighbour_ranges(k);
    REQUIRE(ranges.size() <= std::size_t(CellList<T, Dim>::max_ranges));
    const auto [first, last] = cells.cell_particles(k);
    for (std::uint32_t a = first; a < last; ++a)
      for (const auto& range : ranges)
        for (std::uint32_t b = range.begin; b < range.end; ++b) {
          std::array<int, Dim> img{};
          for (int d = 0; d < Dim; ++d) {
            const double len = double(g.upper[d]) - double(g.lower[d]);
            img[d] = int(std::lround(double(range.shift[d]) / len));
            REQUIRE(std::abs(double(range.shift[d]) - img[d] * len) < 1e-6 * len);
          }
          if (distance2(buf, g, a, b, img) < double(g.cutoff) * double(g.cutoff))
            out.emplace_back(a, b, img);
        }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// buf filled from set and sorted by a cell list of set's grid, which is returned.
template <class T, int Dim>
CellList<T, Dim> sorted(ParticleBuffer<T, Dim>& buf, const PointSet<T, Dim>& set, T dx) {
  biosph::test::fill(buf, set, dx);
  CellList<T, Dim> cells(set.grid);
  cells.rebuild(buf);
  return cells;
}

template <class T, int Dim>
void check_against_brute_force(const PointSet<T, Dim>& set, T dx) {
  ParticleBuffer<T, Dim> buf;
  const auto cells = sorted(buf, set, dx);
  const auto expected = brute_force(buf, set.grid);
  const auto found = from_cells(cells, buf);
  CHECK(found.size() == expected.size());
  CHECK(found == expected); // same pairs, each exactly once, with the same image
  if (found != expected) {  // name the first difference
    std::vector<Neighbour<Dim>> missing;
    std::set_difference(expected.begin(), expected.end(), found.begin(), found.end(),
                        std::back_inserter(missing));
    if (!missing.empty()) {
      const auto [a, b, img] = missing.front();
      MESSAGE("missing pair " << a << " - " << b << ", image of b along x " << img[0]);
      for (int d = 0; d < Dim; ++d)
        MESSAGE("  axis " << d << ": " << buf.template span<field::Position>(d)[a] << " vs "
                          << buf.template span<field::Position>(d)[b]);
    }
  }

  // Each group's particles are contiguous, cover [0, n) once, in increasing order of the
  // cell's Morton key and then of the slab; each particle lies in its group's cell and slab.
  using Cells = CellList<T, Dim>;
  std::size_t next = 0;
  std::uint64_t last_key = 0;
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    const auto [first, last] = cells.cell_particles(k);
    CHECK(first == next);
    CHECK(last > first);
    next = last;
    const auto c = cells.cell_coordinates(k);
    const std::uint32_t slab = cells.cell_slab(k);
    REQUIRE(slab < Cells::slabs_per_cell);
    const std::uint64_t key = (morton_encode<Dim>(c) << Cells::slab_bits) | slab;
    if (k > 0)
      CHECK(key > last_key);
    last_key = key;
    for (std::uint32_t i = first; i < last; ++i)
      for (int d = 0; d < Dim; ++d) {
        const T x = buf.template span<field::Position>(d)[i];
        const double rel = (double(x) - double(set.grid.lower[d])) / double(cells.cell_edge(d));
        const double cell = std::clamp(std::floor(rel), 0.0, double(cells.cells_per_axis()[d] - 1));
        REQUIRE(cell == double(c[d]));
        if (d == 0) { // the slab, but for roundings at a slab's edge (rel is from T's edge)
          const double in_cell =
              std::clamp((rel - cell) * Cells::slabs_per_cell, 0.0, Cells::slabs_per_cell - 1e-9);
          REQUIRE(in_cell >= slab - 1e-4);
          REQUIRE(in_cell <= slab + 1 + 1e-4);
        }
      }
  }
  CHECK(next == buf.size());
}

// Candidates (sum over groups of |group| x |stencil|) against the whole 3^Dim cells around
// each particle's cell: the fraction the slabs save.
template <class T, int Dim>
double candidate_fraction(const CellList<T, Dim>& cells) {
  double cut = 0, whole = 0;
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    const auto [first, last] = cells.cell_particles(k);
    double in_stencil = 0;
    for (const auto& r : cells.neighbour_ranges(k))
      in_stencil += r.end - r.begin;
    cut += (last - first) * in_stencil;
  }
  // the whole stencils: the groups of one cell share its 3^Dim cells
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    if (k > 0 && cells.cell_coordinates(k) == cells.cell_coordinates(k - 1))
      continue;
    std::size_t end = k;
    while (end < cells.cell_count() && cells.cell_coordinates(end) == cells.cell_coordinates(k))
      ++end;
    const double members = cells.cell_particles(end - 1).second - cells.cell_particles(k).first;
    double around = 0;
    for (std::size_t j = 0; j < cells.cell_count(); ++j) {
      bool near = true;
      for (int d = 0; d < Dim; ++d) {
        const long n = cells.cells_per_axis()[d];
        long delta =
            std::labs(long(cells.cell_coordinates(j)[d]) - long(cells.cell_coordinates(k)[d]));
        if (cells.spec().periodic[d])
          delta = std::min(delta, n - delta);
        near = near && delta <= 1;
      }
      if (near)
        around += cells.cell_particles(j).second - cells.cell_particles(j).first;
    }
    whole += members * around;
  }
  return cut / whole;
}

template <class T, int Dim>
void check_candidate_fraction(const PointSet<T, Dim>& set, T dx) {
  ParticleBuffer<T, Dim> buf;
  const double fraction = candidate_fraction(sorted(buf, set, dx));
  MESSAGE(Dim << "D: candidates / whole stencils = " << fraction);
  CHECK(fraction > 0.70);
  CHECK(fraction < 0.80);
}

} // namespace

TEST_CASE_TEMPLATE("cell list == brute force: lattice, jittered, colony, periodic (2D, 3D)", T,
                   float, double) {
  const T dx = T(0.1), cutoff = T(3) * dx; // h = 1.5 dx, support 2h
  SUBCASE("3D lattice") {
    check_against_brute_force(biosph::test::lattice<T, 3>(9, dx, cutoff), dx);
  }
  SUBCASE("3D jittered") {
    check_against_brute_force(biosph::test::lattice<T, 3>(9, dx, cutoff, T(0.6)), dx);
  }
  SUBCASE("3D colony in an empty box") {
    check_against_brute_force(biosph::test::colony<T, 3>(1500, T(5), T(0.15), cutoff), dx);
  }
  SUBCASE("3D periodic, jittered") {
    check_against_brute_force(biosph::test::lattice<T, 3>(10, dx, cutoff, T(0.6), true), dx);
  }
  SUBCASE("3D periodic with one and two cells per axis") {
    // L = 4 dx (one cell of edge >= cutoff) and 6 dx (two cells): several images in the stencil
    check_against_brute_force(biosph::test::lattice<T, 3>(4, dx, cutoff, T(0.5), true), dx);
    check_against_brute_force(biosph::test::lattice<T, 3>(6, dx, cutoff, T(0.5), true), dx);
  }
  SUBCASE("2D lattice, jittered, colony, periodic") {
    check_against_brute_force(biosph::test::lattice<T, 2>(30, dx, cutoff), dx);
    check_against_brute_force(biosph::test::lattice<T, 2>(30, dx, cutoff, T(0.7)), dx);
    check_against_brute_force(biosph::test::colony<T, 2>(1500, T(8), T(0.2), cutoff), dx);
    check_against_brute_force(biosph::test::lattice<T, 2>(31, dx, cutoff, T(0.7), true), dx);
    check_against_brute_force(biosph::test::lattice<T, 2>(5, dx, cutoff, T(0.7), true), dx);
  }
  SUBCASE("particles outside a non-periodic box count in the edge cells") {
    auto set = biosph::test::lattice<T, 3>(8, dx, cutoff, T(0.5));
    for (auto& p : set.x)
      p[0] += T(0.35); // a third of the block pokes out of the box
    check_against_brute_force(set, dx);
  }
}

TEST_CASE_TEMPLATE("cell list: a group's stencil keeps only the slabs of its side cells within "
                   "reach, a quarter fewer candidates",
                   T, float, double) {
  // Side cells are cut to the slabs within the cutoff of the group's: on a uniform lattice
  // with an edge near the cutoff, 5/8 of each of the 2 x 3^(Dim-1) side cells stays, so the
  // candidates fall to (1 + 2 x 5/8) / 3 = 0.75 of the whole stencils. The oracle test above
  // shows that no pair within the cutoff is lost.
  const T dx = T(0.1), cutoff = T(3) * dx;
  check_candidate_fraction(biosph::test::lattice<T, 2>(61, dx, cutoff, T(0.5), true), dx);
  check_candidate_fraction(biosph::test::lattice<T, 3>(13, dx, cutoff, T(0.5), true), dx);
}

TEST_CASE("cell list: positions on periodic axes are wrapped into the box") {
  auto set = biosph::test::lattice<double, 2>(10, 0.1, 0.3, 0.0, true);
  set.x[0] = {-0.05, 1.07};  // outside on both axes
  set.x[1] = {2.05, -1.005}; // more than one period away
  ParticleBuffer<double, 2> buf;
  biosph::test::fill(buf, set, 0.1);
  CellList<double, 2> cells(set.grid);
  cells.rebuild(buf);
  for (std::size_t i = 0; i < buf.size(); ++i)
    for (int d = 0; d < 2; ++d) {
      const double x = buf.span<field::Position>(d)[i];
      CHECK(x >= 0.0);
      CHECK(x < 1.0);
    }
  const auto expected = brute_force(buf, set.grid);
  CHECK(from_cells(cells, buf) == expected);
}

TEST_CASE("cell list: a stale table is reported, not used") {
  auto set = biosph::test::lattice<double, 3>(6, 0.1, 0.3, 0.3);
  ParticleBuffer<double, 3> buf;
  biosph::test::fill(buf, set, 0.1);
  CellList<double, 3> cells(set.grid);
  CHECK_THROWS_AS(cells.check(buf.generation()), StaleCellList); // never built
  cells.rebuild(buf);
  CHECK_NOTHROW(cells.check(buf.generation()));
  std::vector<std::uint32_t> rev(buf.size());
  std::iota(rev.rbegin(), rev.rend(), 0u);
  buf.apply(Permutation(rev));
  CHECK_THROWS_WITH_AS(cells.check(buf.generation()), doctest::Contains("stale"), StaleCellList);
  cells.rebuild(buf);
  CHECK_NOTHROW(cells.check(buf.generation()));
  // sorted but not committed is not usable either
  std::array<std::span<double>, 3> x{buf.span<field::Position>(0), buf.span<field::Position>(1),
                                     buf.span<field::Position>(2)};
  (void)cells.sort(x);
  CHECK_THROWS_AS(cells.check(buf.generation()), StaleCellList);
}

TEST_CASE("cell list: bad boxes and positions are refused with a message") {
  GridSpec<double, 3> g;
  g.upper = {1, 1, 1};
  g.cutoff = 0.3;
  g.periodic = {true, false, false};
  auto make = [&] { return CellList<double, 3>(g); };
  CHECK_NOTHROW(make());
  g.upper[0] = 0.2; // periodic axis shorter than the cutoff
  CHECK_THROWS_WITH_AS(make(), doctest::Contains("periodic axis 0"), std::invalid_argument);
  g.upper[0] = 1;
  g.cutoff = 0;
  CHECK_THROWS_AS(make(), std::invalid_argument);
  g.cutoff = 1e-6; // 1e18 cells
  CHECK_THROWS_WITH_AS(make(), doctest::Contains("cells"), std::invalid_argument);
  g.cutoff = 0.3;
  CellList<double, 3> cells(g);
  std::vector<double> x{0.5, std::nan("")}, y{0.5, 0.5}, z{0.5, 0.5};
  CHECK_THROWS_WITH_AS(cells.sort({std::span(x), std::span(y), std::span(z)}),
                       doctest::Contains("particle 1"), std::domain_error);
}

TEST_CASE("cell list: a table restored from saved keys equals the one they came from") {
  // A checkpoint saves sorted_keys(); a restart restores the table without sorting, even
  // though the particles have moved since (within the skin), so that the restarted run sees
  // exactly the neighbour ranges of the run it continues.
  auto set = biosph::test::lattice<double, 3>(6, 0.1, 0.3, 0.3);
  ParticleBuffer<double, 3> buf;
  biosph::test::fill(buf, set, 0.1);
  CellList<double, 3> cells(set.grid);
  cells.rebuild(buf);
  const auto keys = cells.sorted_keys();
  for (std::size_t i = 0; i < buf.size(); ++i) // move a little, as between two sorts
    buf.span<field::Position>(0)[i] += 0.004 * std::sin(double(i));
  CellList<double, 3> restored(set.grid);
  restored.restore(keys, buf.generation());
  REQUIRE(restored.cell_count() == cells.cell_count());
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    CHECK(restored.cell_particles(k) == cells.cell_particles(k));
    const auto a = cells.neighbour_ranges(k), b = restored.neighbour_ranges(k);
    REQUIRE(a.size() == b.size());
    for (std::size_t q = 0; q < a.size(); ++q) {
      CHECK(a[q].begin == b[q].begin);
      CHECK(a[q].end == b[q].end);
    }
  }
  CHECK_NOTHROW(restored.check(buf.generation()));
  auto unsorted = keys;
  std::swap(unsorted.front(), unsorted.back());
  CHECK_THROWS_AS(restored.restore(unsorted, buf.generation()), std::invalid_argument);
}
