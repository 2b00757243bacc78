// The total-Lagrangian solid (physics/total_lagrangian.hpp): its sums against exact answers.
#include "biosph/graph/parallel.hpp"
#include "biosph/physics/geometry.hpp"
#include "biosph/physics/solid.hpp"
#include "biosph/physics/total_lagrangian.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <vector>

using namespace biosph;
using namespace biosph::kernels;
using Phase = kernels::Phase;

namespace {

// A block of 12 x 8 solid particles, made (the reference configuration) across the periodic
// x boundary of the domain, then moved to x = G X + c (wrapped into the domain) with velocity
// v = A x. Returns the buffer and a cell list built on it.
struct AffineBlock {
  static constexpr double dx = 0.01;
  static constexpr double G[2][2] = {{1.1, 0.3}, {-0.1, 0.95}}; // F of the motion, det 1.075
  static constexpr double A[2][2] = {{0.3, -1.1}, {0.7, 0.2}};  // L of the velocity field
  static constexpr double period = 0.4;
  ParticleBuffer<double, 2> buf;
  GridSpec<double, 2> grid;
  SmoothingKernel<double, 2> kernel = SmoothingKernel<double, 2>::from_spacing(dx);
  physics::ReferenceSetting<double, 2> setting{kernel, {}};

  AffineBlock() {
    physics::ParticleSet<double, 2> set;
    set.add_box({period - 0.06, -0.04}, {period + 0.06, 0.04}, dx, Phase::biofilm, 1000);
    set.write(buf); // X = x, some X past the domain's upper end: wrapped below like x
    grid.lower = {0, -0.2};
    grid.upper = {period, 0.2};
    grid.periodic = {true, false};
    grid.cutoff = kernel.support();
    setting.solid = physics::SolidParams::from_shear_modulus(1e5, 0.3, 1000);
    setting.period = {period, 0};
    for (std::size_t i = 0; i < buf.size(); ++i) {
      const double X = buf.span<field::Position>(0)[i], Y = buf.span<field::Position>(1)[i];
      const double x = G[0][0] * X + G[0][1] * Y + 0.003, y = G[1][0] * X + G[1][1] * Y;
      buf.span<physics::field::ReferencePosition>(0)[i] =
          std::fmod(X, period); // either image will do
      buf.span<field::Position>(0)[i] = x - period * std::floor(x / period);
      buf.span<field::Position>(1)[i] = y;
      buf.span<field::Velocity>(0)[i] = A[0][0] * x + A[0][1] * y;
      buf.span<field::Velocity>(1)[i] = A[1][0] * x + A[1][1] * y;
    }
  }
};

} // namespace

// F = sum_b V0_b (x_b - x_a) (x) C0^T grad0 W and L = Fdot F^-1 reproduce an affine motion at
// every particle, the free surfaces, the corners and the pairs across the periodic boundary
// included: C0 makes the sums exact for linear fields whatever part of the support is cut.
TEST_CASE("total-Lagrangian kinematics: F and L are exact for an affine motion up to the free "
          "surface and across a periodic boundary") {
  AffineBlock b;
  CellList<double, 2> cells(b.grid);
  cells.rebuild(b.buf);
  const physics::CellBlock all{0, cells.cell_count()};
  physics::reference_deformation(
      cells, b.setting, physics::make_view<physics::ReferenceDeformationView<double, 2>>(b.buf),
      all);
  physics::reference_rates(cells, b.setting,
                           physics::make_view<physics::ReferenceRatesView<double, 2>>(b.buf), all);
  double worst_f = 0, worst_l = 0, worst_rho = 0;
  const double trace = AffineBlock::A[0][0] + AffineBlock::A[1][1];
  for (std::size_t i = 0; i < b.buf.size(); ++i) {
    for (int c = 0; c < 4; ++c) {
      worst_f = std::max(worst_f, std::abs(b.buf.span<physics::field::DeformationGradient>(c)[i] -
                                           AffineBlock::G[c / 2][c % 2]));
      worst_l = std::max(worst_l, std::abs(b.buf.span<field::VelocityGradient>(c)[i] -
                                           AffineBlock::A[c / 2][c % 2]));
    }
    worst_rho = std::max(worst_rho, std::abs(b.buf.span<field::DensityRate>()[i] + 1000 * trace));
  }
  // The pairs across the periodic seam count: every particle whose reference support is whole
  // (3 dx from the block's reference surfaces) has the same C0 as the others, the ones next to
  // the seam at X = 0.4 included.
  double seam = 0;
  std::array<double, 4> interior{};
  bool first = true;
  for (std::size_t i = 0; i < b.buf.size(); ++i) {
    double X = b.buf.span<physics::field::ReferencePosition>(0)[i];
    X += X < 0.2 ? AffineBlock::period : 0; // the block's own frame
    const double Y = b.buf.span<physics::field::ReferencePosition>(1)[i];
    if (std::abs(X - AffineBlock::period) > 0.03 || std::abs(Y) > 0.01)
      continue;
    for (int c = 0; c < 4; ++c) {
      const double c0 = b.buf.span<physics::field::GradientCorrection>(c)[i];
      if (first)
        interior[c] = c0;
      seam = std::max(seam, std::abs(c0 - interior[c]));
    }
    first = false;
  }
  CHECK(!first);
  CHECK(seam < 1e-12);
  MESSAGE("affine motion over " << b.buf.size() << " particles: largest error of F " << worst_f
                                << ", of L " << worst_l << ", of drho/dt " << worst_rho
                                << " kg/m^3/s; C0 spread over the whole supports " << seam);
  CHECK(worst_f < 1e-12);
  CHECK(worst_l < 1e-12);
  CHECK(worst_rho < 1e-9); // rho |tr L| = 500
}

// Ganzenmueller's penalty vanishes where the particles follow F (an affine motion: every
// x_ab = F X_ab), and pulls a particle moved off that motion back along its displacement.
TEST_CASE("total-Lagrangian hourglass penalty: zero for an affine motion, restoring for a "
          "particle moved off it") {
  AffineBlock b;
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    for (int d = 0; d < 2; ++d)
      b.buf.span<field::Velocity>(d)[i] = 0; // no viscosity
  CellList<double, 2> cells(b.grid);
  auto accelerations = [&] {
    cells.rebuild(b.buf);
    const physics::CellBlock block{0, cells.cell_count()};
    physics::reference_deformation(
        cells, b.setting, physics::make_view<physics::ReferenceDeformationView<double, 2>>(b.buf),
        block);
    for (std::size_t i = 0; i < b.buf.size(); ++i)
      for (int c = 0; c < 4; ++c) {
        b.buf.span<physics::field::StressTerm>(c)[i] = 0; // penalty alone
        b.buf.span<field::Acceleration>(c % 2)[i] = 0;
      }
    physics::reference_momentum(
        cells, b.setting, physics::make_view<physics::ReferenceMomentumView<double, 2>>(b.buf),
        block);
  };
  accelerations();
  double worst = 0;
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    worst = std::max(worst, std::hypot(b.buf.span<field::Acceleration>(0)[i],
                                       b.buf.span<field::Acceleration>(1)[i]));
  // Scale: the penalty of a 1 % stretch, alpha E / rho0 * 0.01 / dx
  const double scale = 0.1 * b.setting.solid.youngs_modulus / 1000 * 0.01 / AffineBlock::dx;
  MESSAGE("affine motion: largest penalty acceleration "
          << worst << " m/s^2 (1 % stretch: " << scale << ")");
  CHECK(worst < 1e-9 * scale);

  // Move the particle nearest the block's centre by 0.1 dx along +x.
  std::size_t moved = 0;
  double best = 1e9;
  const double cx = 0.003 + AffineBlock::G[0][0] * AffineBlock::period;
  const double cy = AffineBlock::G[1][0] * AffineBlock::period;
  for (std::size_t i = 0; i < b.buf.size(); ++i) {
    const double d = std::hypot(b.buf.span<field::Position>(0)[i] - std::fmod(cx, 0.4),
                                b.buf.span<field::Position>(1)[i] - cy);
    if (d < best) {
      best = d;
      moved = b.buf.span<field::Id>()[i];
    }
  }
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    if (b.buf.span<field::Id>()[i] == moved)
      b.buf.span<field::Position>(0)[i] += 0.1 * AffineBlock::dx;
  accelerations();
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    if (b.buf.span<field::Id>()[i] == moved) {
      const double ax = b.buf.span<field::Acceleration>(0)[i];
      const double ay = b.buf.span<field::Acceleration>(1)[i];
      MESSAGE("moved 0.1 dx along +x: penalty acceleration (" << ax << ", " << ay << ")");
      CHECK(ax < -0.1 * scale); // back towards where F puts it
      CHECK(std::abs(ay) < 0.5 * std::abs(ax));
    }
}

namespace {
// The solid ids each solid particle's list row names, by the row's own id (the oracle below
// builds the same from X by brute force).
std::map<std::uint64_t, std::set<std::uint64_t>> listed_pairs(AffineBlock& b,
                                                              const CellList<double, 2>& cells) {
  const auto view = physics::make_view<physics::ReferenceMomentumView<double, 2>>(b.buf);
  cells.check(view.generation());
  physics::ReferenceNeighbours<double, 2>::Particles p;
  p.size = b.buf.size();
  p.generation = view.generation();
  p.id = view.get<field::Id>();
  p.phase = view.get<field::PhaseTag>();
  p.reference = view.get_all<physics::field::ReferencePosition>();
  const auto list = b.setting.neighbours->bind(b.kernel, b.setting.period, p);
  std::map<std::uint64_t, std::set<std::uint64_t>> pairs;
  for (auto row = list.rows_begin; row != list.rows_end; ++row) {
    auto& mine = pairs[p.id[row->index]];
    for (auto e = row->begin; e < row->end; ++e)
      mine.insert(p.id[list.neighbour[e]]);
  }
  return pairs;
}

std::map<std::uint64_t, std::array<double, 2>>
accelerations_by_id(AffineBlock& b, const CellList<double, 2>& cells) {
  const physics::CellBlock all{0, cells.cell_count()};
  physics::reference_deformation(
      cells, b.setting, physics::make_view<physics::ReferenceDeformationView<double, 2>>(b.buf),
      all);
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    for (int c = 0; c < 4; ++c) {
      b.buf.span<physics::field::StressTerm>(c)[i] =
          1e3 * (c + 1) * b.buf.span<field::Position>(c % 2)[i];
      b.buf.span<field::Acceleration>(c % 2)[i] = 0;
    }
  physics::reference_momentum(
      cells, b.setting, physics::make_view<physics::ReferenceMomentumView<double, 2>>(b.buf), all);
  std::map<std::uint64_t, std::array<double, 2>> a;
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    a[b.buf.span<field::Id>()[i]] = {b.buf.span<field::Acceleration>(0)[i],
                                     b.buf.span<field::Acceleration>(1)[i]};
  return a;
}
} // namespace

// The list holds exactly the solid pairs inside the support by X (nearest periodic image),
// walls left out, and follows the particles through a re-sort without being made again; the
// sums, taken in list order, are then bit-identical particle by particle.
TEST_CASE("total-Lagrangian neighbours: every solid pair inside the reference support, across "
          "the periodic seam, kept through a re-sort with bit-identical sums") {
  AffineBlock b;
  for (std::size_t i = 0; i < b.buf.size(); i += 7) // a few walls: neither rows nor neighbours
    b.buf.span<field::PhaseTag>()[i] = std::uint8_t(Phase::wall);
  CellList<double, 2> cells(b.grid);
  cells.rebuild(b.buf);

  std::map<std::uint64_t, std::set<std::uint64_t>> oracle;
  const double support = b.kernel.support();
  std::size_t across_seam = 0;
  for (std::size_t i = 0; i < b.buf.size(); ++i) {
    if (b.buf.span<field::PhaseTag>()[i] != std::uint8_t(Phase::biofilm))
      continue;
    auto& mine = oracle[b.buf.span<field::Id>()[i]];
    for (std::size_t j = 0; j < b.buf.size(); ++j) {
      if (j == i || b.buf.span<field::PhaseTag>()[j] != std::uint8_t(Phase::biofilm))
        continue;
      double X = b.buf.span<physics::field::ReferencePosition>(0)[i] -
                 b.buf.span<physics::field::ReferencePosition>(0)[j];
      const double raw = X;
      X -= AffineBlock::period * std::nearbyint(X / AffineBlock::period);
      const double Y = b.buf.span<physics::field::ReferencePosition>(1)[i] -
                       b.buf.span<physics::field::ReferencePosition>(1)[j];
      if (X * X + Y * Y < support * support) {
        mine.insert(b.buf.span<field::Id>()[j]);
        across_seam += raw != X;
      }
    }
  }
  const auto listed = listed_pairs(b, cells);
  std::size_t pairs = 0;
  for (const auto& [id, set] : oracle)
    pairs += set.size();
  MESSAGE(oracle.size() << " solid particles, " << pairs << " reference pairs, " << across_seam
                        << " of them across the periodic seam");
  CHECK(across_seam > 0);
  CHECK(listed == oracle);
  CHECK(b.setting.neighbours->pair_count() == pairs);
  const auto before = accelerations_by_id(b, cells);

  // Reverse the buffer; the (stable) sort then reverses each cell's order.
  std::vector<std::uint32_t> reverse(b.buf.size());
  for (std::size_t k = 0; k < reverse.size(); ++k)
    reverse[k] = std::uint32_t(reverse.size() - 1 - k);
  const std::vector<std::uint64_t> ids_before(b.buf.span<field::Id>().begin(),
                                              b.buf.span<field::Id>().end());
  b.buf.apply(Permutation(std::move(reverse)));
  cells.rebuild(b.buf);
  std::size_t moved = 0;
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    moved += b.buf.span<field::Id>()[i] != ids_before[i];
  MESSAGE("the re-sort moved " << moved << " particles");
  CHECK(moved > b.buf.size() / 2);
  CHECK(listed_pairs(b, cells) == oracle);
  CHECK(accelerations_by_id(b, cells) == before);
  CHECK(b.setting.neighbours->builds() == 1);

  // A particle that turns detached (erosion) keeps its place in the list, which is not made
  // again: its phase weighs it out of its neighbours' sums, and it has none of its own.
  const std::uint64_t eroded = b.buf.span<field::Id>()[3];
  REQUIRE(b.buf.span<field::PhaseTag>()[3] == std::uint8_t(Phase::biofilm));
  b.buf.span<field::PhaseTag>()[3] = std::uint8_t(Phase::detached);
  cells.rebuild(b.buf);
  CHECK(listed_pairs(b, cells) == oracle);
  CHECK(b.setting.neighbours->builds() == 1);
  const auto without = accelerations_by_id(b, cells);
  CHECK(without.at(eroded) == std::array<double, 2>{0, 0});
  std::size_t changed = 0;
  for (const auto& id : oracle.at(eroded))
    changed += without.at(id) != before.at(id);
  CHECK(changed == oracle.at(eroded).size());
  // A particle made solid (growth) is not listed: at the next re-order the list is made again.
  std::size_t wall = 0;
  while (b.buf.span<field::PhaseTag>()[wall] != std::uint8_t(Phase::wall))
    ++wall;
  const std::uint64_t grown = b.buf.span<field::Id>()[wall];
  b.buf.span<field::PhaseTag>()[wall] = std::uint8_t(Phase::biofilm);
  std::vector<std::uint32_t> again(b.buf.size());
  for (std::size_t k = 0; k < again.size(); ++k)
    again[k] = std::uint32_t(again.size() - 1 - k);
  b.buf.apply(Permutation(std::move(again)));
  cells.rebuild(b.buf);
  CHECK(listed_pairs(b, cells).count(grown) == 1);
  CHECK(b.setting.neighbours->builds() == 2);
}

// Stretched to 1.8 times its length, pairs of the block such as X_ab = (2 dx, 0) lie beyond the
// cell list's cutoff (3.6 dx against the support's 3 dx). They keep acting: C0, a sum over the
// pairs, comes out as it was unstretched (the cell list's pairs would give another one) and F
// stays exact.
TEST_CASE("total-Lagrangian neighbours: a pair stretched past the cutoff keeps acting") {
  AffineBlock b;
  CellList<double, 2> cells(b.grid);
  cells.rebuild(b.buf);
  auto deform = [&] {
    const physics::CellBlock all{0, cells.cell_count()};
    physics::reference_deformation(
        cells, b.setting, physics::make_view<physics::ReferenceDeformationView<double, 2>>(b.buf),
        all);
    std::map<std::uint64_t, std::array<double, 8>> by_id; // C0, then F
    for (std::size_t i = 0; i < b.buf.size(); ++i)
      for (int c = 0; c < 4; ++c) {
        by_id[b.buf.span<field::Id>()[i]][c] = b.buf.span<physics::field::GradientCorrection>(c)[i];
        by_id[b.buf.span<field::Id>()[i]][4 + c] =
            b.buf.span<physics::field::DeformationGradient>(c)[i];
      }
    return by_id;
  };
  const auto unstretched = deform();
  const double stretch = 1.8;
  for (std::size_t i = 0; i < b.buf.size(); ++i) { // x = 1.8 X + 0.01 (wrapped), y = Y
    double X = b.buf.span<physics::field::ReferencePosition>(0)[i];
    X += X < 0.2 ? AffineBlock::period : 0; // the block's own frame, across the seam
    const double x = stretch * X + 0.01;
    b.buf.span<field::Position>(0)[i] =
        x - AffineBlock::period * std::floor(x / AffineBlock::period);
    b.buf.span<field::Position>(1)[i] = b.buf.span<physics::field::ReferencePosition>(1)[i];
  }
  cells.rebuild(b.buf);
  const auto stretched = deform();
  double worst_c0 = 0, worst_f = 0;
  for (const auto& [id, s] : stretched) {
    const auto& u = unstretched.at(id);
    for (int c = 0; c < 4; ++c) {
      worst_c0 = std::max(worst_c0, std::abs(s[c] - u[c]));
      const double F = c == 0 ? stretch : c == 3 ? 1.0 : 0.0;
      worst_f = std::max(worst_f, std::abs(s[4 + c] - F));
    }
  }
  MESSAGE("stretched 1.8x: C0 moved by at most " << worst_c0 << ", F off by at most " << worst_f);
  CHECK(worst_c0 < 1e-12);
  CHECK(worst_f < 1e-12);
}

namespace {
// Every output of the three passes (L, F, C0, drho/dt, a per particle) after running them with
// `parallel`, on a stress term that varies over the block.
std::vector<double> pass_outputs(AffineBlock& b, const CellList<double, 2>& cells,
                                 const kernels::ParallelFor& parallel) {
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    for (int c = 0; c < 4; ++c)
      b.buf.span<physics::field::StressTerm>(c)[i] =
          1e3 * (c + 1) * b.buf.span<field::Position>(c % 2)[i];
  const physics::CellBlock all{0, cells.cell_count()};
  for (std::size_t i = 0; i < b.buf.size(); ++i)
    for (int d = 0; d < 2; ++d)
      b.buf.span<field::Acceleration>(d)[i] = 0;
  physics::reference_rates(cells, b.setting,
                           physics::make_view<physics::ReferenceRatesView<double, 2>>(b.buf), all,
                           parallel);
  physics::reference_deformation(
      cells, b.setting, physics::make_view<physics::ReferenceDeformationView<double, 2>>(b.buf),
      all, parallel);
  physics::reference_momentum(cells, b.setting,
                              physics::make_view<physics::ReferenceMomentumView<double, 2>>(b.buf),
                              all, parallel);
  std::vector<double> out;
  for (std::size_t i = 0; i < b.buf.size(); ++i) {
    for (int c = 0; c < 4; ++c) {
      out.push_back(b.buf.span<field::VelocityGradient>(c)[i]);
      out.push_back(b.buf.span<physics::field::DeformationGradient>(c)[i]);
      out.push_back(b.buf.span<physics::field::GradientCorrection>(c)[i]);
    }
    out.push_back(b.buf.span<field::DensityRate>()[i]);
    for (int d = 0; d < 2; ++d)
      out.push_back(b.buf.span<field::Acceleration>(d)[i]);
  }
  return out;
}
constexpr std::size_t outputs_per_particle = 15;
} // namespace

// The stages run once over every cell and split the rows through their ParallelFor: any split
// and any thread count give the serial pass's bits, since each row sums in its list's order.
TEST_CASE("total-Lagrangian passes: rows split in chunks on threads give the serial bits") {
  AffineBlock b;
  CellList<double, 2> cells(b.grid);
  cells.rebuild(b.buf);
  const auto serial = pass_outputs(b, cells, kernels::serial_for);
  std::size_t nonzero = 0;
  for (const double v : serial)
    nonzero += v != 0;
  CHECK(nonzero > serial.size() / 2); // the passes wrote something to compare
  for (const std::size_t threads : {std::size_t(1), std::size_t(2)}) {
    graph::ThreadLimit limit{threads};
    for (const std::size_t grain : {std::size_t(1), std::size_t(7), std::size_t(64)}) {
      const auto split = pass_outputs(b, cells, graph::parallel_chunks(grain));
      CAPTURE(threads);
      CAPTURE(grain);
      CHECK(split == serial);
    }
  }
}

// The SIMD rows (batches over a row's entries, b's fields read lane by lane, the lanes past the
// row's end masked) against the scalar loop, on a jittered block with some particles detached
// (their pairs weighed out through the phase bytes read for b) and rows of every length modulo
// a batch.
// The two add the same terms in another order: the sums differ by a few ulp of the largest
// term (~20 terms of similar size), and the 2 x 2 inversions of F and M0 (condition number
// below 10 here) scale that; 1e-13 of each output's largest value bounds both.
TEST_CASE("total-Lagrangian passes: the SIMD rows give the scalar loop's sums") {
  AffineBlock b;
  std::uint64_t state = 12345; // a fixed LCG: the jitter is the same on every run
  auto jitter = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return double(state >> 11) / double(1ULL << 53) - 0.5;
  };
  for (std::size_t i = 0; i < b.buf.size(); ++i) {
    for (int d = 0; d < 2; ++d) {
      b.buf.span<field::Position>(d)[i] += 0.1 * AffineBlock::dx * jitter();
      b.buf.span<field::Velocity>(d)[i] += 0.2 * jitter();
    }
    if (i % 11 == 3)
      b.buf.span<field::PhaseTag>()[i] = std::uint8_t(Phase::detached);
  }
  CellList<double, 2> cells(b.grid);
  cells.rebuild(b.buf);
  b.setting.backend = kernels::Backend::scalar;
  const auto scalar = pass_outputs(b, cells, kernels::serial_for);
  b.setting.backend = kernels::Backend::simd;
  const auto simd = pass_outputs(b, cells, kernels::serial_for);
  // rows of every length modulo the widest batch (8 doubles), or the test would not reach
  // every count of masked lanes
  const auto pairs = listed_pairs(b, cells);
  std::set<std::size_t> remainders;
  for (const auto& [id, row] : pairs)
    remainders.insert(row.size() % 8);
  CAPTURE(remainders.size());
  REQUIRE(remainders.size() == 8);
  REQUIRE(scalar.size() == simd.size());
  double worst = 0;
  for (std::size_t k = 0; k < outputs_per_particle; ++k) {
    double largest = 0, diff = 0;
    for (std::size_t i = k; i < scalar.size(); i += outputs_per_particle) {
      largest = std::max(largest, std::abs(scalar[i]));
      diff = std::max(diff, std::abs(simd[i] - scalar[i]));
    }
    CAPTURE(k);
    CHECK(largest > 0);
    CHECK(diff <= 1e-13 * largest);
    worst = std::max(worst, diff / largest);
  }
  MESSAGE("SIMD against scalar: worst difference " << worst << " of an output's largest value");
}
