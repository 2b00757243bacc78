#include "biosph/kernels/operators.hpp"
#include "support/point_sets.hpp"
#include "support/test_fields.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

using namespace biosph::kernels;
namespace bt = biosph::test;

namespace {

template <class T, int Dim>
struct System {
  ParticleBuffer<T, Dim> buf;
  CellList<T, Dim> cells;
  SmoothingKernel<T, Dim> kernel;
  T dx;

  System(const bt::PointSet<T, Dim>& set, T dx_, T rho0 = 1000)
      : cells(set.grid)
      , kernel(SmoothingKernel<T, Dim>::from_spacing(dx_))
      , dx(dx_) {
    bt::fill(buf, set, dx, rho0);
    cells.rebuild(buf);
  }
  auto density_view() {
    return buf.template view<In<field::Position>, In<field::Mass>, Out<field::Density>>();
  }
  auto continuity_view() {
    return buf.template view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                             Out<field::DensityRate>>();
  }
  auto gradient_view() {
    return buf.template view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                             In<field::Density>, Out<field::VelocityGradient>>();
  }
  auto laplacian_view() {
    return buf.template view<In<field::Position>, In<field::Mass>, In<field::Density>>();
  }
  template <class F>
  void set_velocity(F&& v) {
    for (std::size_t i = 0; i < buf.size(); ++i) {
      std::array<T, Dim> x;
      for (int d = 0; d < Dim; ++d)
        x[d] = buf.template span<field::Position>(d)[i];
      const auto u = v(x);
      for (int d = 0; d < Dim; ++d)
        buf.template span<field::Velocity>(d)[i] = u[d];
    }
  }
  /// Particles at least one support radius inside the lattice block [0, n dx]^Dim.
  std::vector<std::size_t> interior(int n) {
    std::vector<std::size_t> out;
    const T margin = kernel.support() + dx / 2;
    for (std::size_t i = 0; i < buf.size(); ++i) {
      bool in = true;
      for (int d = 0; d < Dim; ++d) {
        const T x = buf.template span<field::Position>(d)[i];
        in = in && x > margin && x < T(n) * dx - margin;
      }
      if (in)
        out.push_back(i);
    }
    return out;
  }
};

using Dims = std::integral_constant<int, 3>;

} // namespace

TEST_CASE_TEMPLATE("operators on a lattice: density, gradient, continuity, Laplacian", D,
                   std::integral_constant<int, 2>, std::integral_constant<int, 3>) {
  constexpr int Dim = D::value;
  const int n = Dim == 3 ? 12 : 30;
  const double dx = 1e-6, rho0 = 1000; // micrometre spacing, as in the paper
  System<double, Dim> s(bt::lattice<double, Dim>(n, dx, 3 * dx), dx, rho0);
  const auto inner = s.interior(n);
  REQUIRE(inner.size() > 10);
  const auto all = all_cells(s.cells);

  // The lattice moment M_ij = sum_b V_b (x_b - x_a)_i (grad_a W)_j, by brute force over offsets.
  // A consistent gradient needs M = I; on this lattice with h = 1.5 dx it deviates by the
  // kernel's discretisation error, which the tolerances below are built from.
  // Likewise the lattice sum S = sum_b V_b W_ab, which is 1 + 1.8e-3 (3D) / 1 + 3.4e-3 (2D) for
  // the cubic spline at h = 1.5 dx (see test_smoothing_kernel.cpp).
  double moment = 0; // M_xx (= M_yy = M_zz by symmetry; off-diagonals vanish)
  double lattice_sum = 0;
  for (int i = -4; i <= 4; ++i)
    for (int j = -4; j <= 4; ++j)
      for (int k = (Dim == 3 ? -4 : 0); k <= (Dim == 3 ? 4 : 0); ++k) {
        const double rx = i * dx, r2 = (i * i + j * j + k * k) * dx * dx;
        moment += -std::pow(dx, Dim) * rx * rx * s.kernel(r2).f; // (x_b-x_a) = -r_ab
        lattice_sum += std::pow(dx, Dim) * s.kernel(r2).w;
      }
  const double moment_error = std::abs(moment - 1.0);
  MESSAGE("lattice moment M_xx - 1 = " << moment - 1.0
                                       << ", lattice sum - 1 = " << lattice_sum - 1);
  // Independent numpy values of M_xx - 1 at h = 1.5 dx: 6.7245e-3 (2D), 1.01228e-2 (3D).
  CHECK(moment - 1 ==
        doctest::Approx(Dim == 3 ? 0.010122810111530933 : 0.006724514752872279).epsilon(1e-9));

  for (auto backend : {Backend::scalar, Backend::simd}) {
    CAPTURE(int(backend));
    SUBCASE("summation density = rho0 S, i.e. rho0 within the kernel's lattice error") {
      summation_density(s.cells, s.kernel, s.density_view(), backend, all);
      for (auto i : inner) {
        const double rho = s.buf.template span<field::Density>()[i];
        REQUIRE(std::abs(rho / (rho0 * lattice_sum) - 1) < 1e-12);
        REQUIRE(std::abs(rho / rho0 - 1) < (Dim == 3 ? 2e-3 : 3.5e-3));
      }
    }
    SUBCASE("velocity gradient of a linear field is A M, i.e. A within the moment error") {
      const double A[3][3] = {{0.3, -1.2, 0.7}, {2.0, 0.1, -0.4}, {-0.9, 0.5, 1.1}};
      s.set_velocity([&](const std::array<double, Dim>& x) {
        std::array<double, Dim> v{};
        for (int i = 0; i < Dim; ++i)
          for (int j = 0; j < Dim; ++j)
            v[i] += A[i][j] * x[j] + 5.0; // + uniform drift
        return v;
      });
      velocity_gradient(s.cells, s.kernel, s.gradient_view(), backend, all);
      for (auto a : inner)
        for (int i = 0; i < Dim; ++i)
          for (int j = 0; j < Dim; ++j) {
            const double L = s.buf.template span<field::VelocityGradient>(i * Dim + j)[a];
            // exact for the discrete operator (round-off of ~100 terms of size |A| x),
            REQUIRE(std::abs(L - A[i][j] * moment) < 1e-9);
            // and consistent to the lattice moment error
            REQUIRE(std::abs(L - A[i][j]) <= std::abs(A[i][j]) * moment_error + 1e-9);
          }
    }
    SUBCASE("continuity: zero for a uniform translation, -rho d eps for an expansion") {
      s.set_velocity([](const std::array<double, Dim>&) {
        std::array<double, Dim> v;
        v.fill(0.25);
        return v;
      });
      continuity_rate(s.cells, s.kernel, s.continuity_view(), backend, all);
      for (std::size_t i = 0; i < s.buf.size(); ++i)
        REQUIRE(s.buf.template span<field::DensityRate>()[i] == 0.0); // every v_ab is exactly 0
      const double eps = 0.01; // v = eps x: div v = d eps, drho/dt = -rho d eps
      s.set_velocity([&](const std::array<double, Dim>& x) {
        std::array<double, Dim> v;
        for (int d = 0; d < Dim; ++d)
          v[d] = eps * x[d];
        return v;
      });
      continuity_rate(s.cells, s.kernel, s.continuity_view(), backend, all);
      for (auto i : inner) {
        const double rate = s.buf.template span<field::DensityRate>()[i];
        REQUIRE(std::abs(rate - (-rho0 * Dim * eps * moment)) < 1e-9 * rho0 * eps);
        REQUIRE(std::abs(rate / (-rho0 * Dim * eps) - 1) <= moment_error + 1e-9);
      }
    }
    SUBCASE("Laplacian of |x|^2 is 2 d within the regularisation error") {
      std::vector<double> f(s.buf.size()), lap(s.buf.size());
      for (std::size_t i = 0; i < f.size(); ++i) {
        double r2 = 0;
        for (int d = 0; d < Dim; ++d)
          r2 += std::pow(s.buf.template span<field::Position>(d)[i] / dx, 2);
        f[i] = r2; // in units of dx^2, so lap f = 2 d / dx^2
      }
      scalar_laplacian(s.cells, s.kernel, s.laplacian_view(), std::span<const double>(f),
                       std::span<double>(lap), backend, all);
      // The discrete sum is -2 sum_b V_b F r^4 / (r^2 + eps): it differs from 2 d by the lattice
      // moment error and by eps / r^2 ~ 0.01 h^2 / r^2 weighted over the support (~1 %).
      double expect_discrete = 0;
      for (int i = -4; i <= 4; ++i)
        for (int j = -4; j <= 4; ++j)
          for (int k = (Dim == 3 ? -4 : 0); k <= (Dim == 3 ? 4 : 0); ++k) {
            const double r2 = (i * i + j * j + k * k) * dx * dx;
            const double e2 = 0.01 * s.kernel.h() * s.kernel.h();
            expect_discrete += -2 * std::pow(dx, Dim) * s.kernel(r2).f * r2 * r2 / (r2 + e2);
          }
      expect_discrete /= dx * dx;
      const double analytic = 2.0 * Dim / (dx * dx);
      MESSAGE("Laplacian lattice relative error " << expect_discrete / analytic - 1);
      CHECK(std::abs(expect_discrete / analytic - 1) < 0.02);
      for (auto i : inner) {
        REQUIRE(std::abs(lap[i] - expect_discrete) < 1e-8 * analytic);
        REQUIRE(std::abs(lap[i] / analytic - 1) < 0.02);
      }
    }
  }
}

namespace {
// Random state on a jittered lattice, for backend comparisons.
template <class T, int Dim>
System<T, Dim> random_system(int n, bool periodic) {
  const T dx = T(0.01);
  System<T, Dim> s(bt::lattice<T, Dim>(n, dx, T(3) * dx, T(0.5), periodic, 21), dx);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1, 1);
  for (std::size_t i = 0; i < s.buf.size(); ++i) {
    for (int d = 0; d < Dim; ++d)
      s.buf.template span<field::Velocity>(d)[i] = T(u(rng));
    s.buf.template span<field::Density>()[i] = T(1000 * (1 + 0.05 * u(rng)));
    s.buf.template span<field::Mass>()[i] *= T(1 + 0.1 * u(rng));
    s.buf.template span<biosph::test_field::Scalar>()[i] = T(u(rng));
  }
  return s;
}

// |simd - scalar| <= tol * max |scalar| over the field (normwise: components that are sums of
// cancelling terms are compared on the scale of the field, not on their own tiny value).
template <class T>
void check_close(std::span<const T> simd, std::span<const T> scalar, double tol) {
  double scale = 0, worst = 0;
  for (std::size_t i = 0; i < scalar.size(); ++i)
    scale = std::max(scale, std::abs(double(scalar[i])));
  for (std::size_t i = 0; i < scalar.size(); ++i)
    worst = std::max(worst, std::abs(double(simd[i]) - double(scalar[i])));
  CAPTURE(scale);
  CAPTURE(worst);
  CHECK(scale > 0);
  CHECK(worst <= tol * scale);
}

template <class T, int Dim>
void compare_backends(bool periodic, KernelShape shape) {
  CAPTURE(to_string(shape));
  const double tol = std::is_same_v<T, double> ? 1e-12 : 1e-5;
  auto s = random_system<T, Dim>(Dim == 3 ? 11 : 40, periodic);
  s.kernel = SmoothingKernel<T, Dim>::from_spacing(s.dx, T(default_h_over_dx), shape);
  const auto all = all_cells(s.cells);
  auto both = [&](auto&& run, auto&& result) {
    run(Backend::scalar);
    const auto ref = result();
    run(Backend::simd);
    const auto got = result();
    for (std::size_t c = 0; c < ref.size(); ++c)
      check_close<T>(std::span<const T>(got[c]), std::span<const T>(ref[c]), tol);
  };
  auto copy = [&](auto tag, int comps) {
    std::vector<std::vector<T>> out;
    for (int c = 0; c < comps; ++c) {
      auto sp = s.buf.template span<decltype(tag)>(c);
      out.emplace_back(sp.begin(), sp.end());
    }
    return out;
  };
  both([&](Backend b) { summation_density(s.cells, s.kernel, s.density_view(), b, all); },
       [&] { return copy(field::Density{}, 1); });
  both([&](Backend b) { continuity_rate(s.cells, s.kernel, s.continuity_view(), b, all); },
       [&] { return copy(field::DensityRate{}, 1); });
  both([&](Backend b) { velocity_gradient(s.cells, s.kernel, s.gradient_view(), b, all); },
       [&] { return copy(field::VelocityGradient{}, Dim * Dim); });
  both(
      [&](Backend b) {
        scalar_laplacian(s.cells, s.kernel, s.laplacian_view(),
                         std::span<const T>(s.buf.template span<biosph::test_field::Scalar>()),
                         s.buf.template span<biosph::test_field::ScalarRate>(), b, all);
      },
      [&] { return copy(biosph::test_field::ScalarRate{}, 1); });
  // max is exact and sqrt correctly rounded in both: bit-identical. A plain loop here agrees to
  // rounding only: the compiler may contract its v2 += v v into a fused multiply-add where the
  // driver's sum is not (or the other way round), which moves the last bit.
  auto speeds = s.buf.template view<In<field::Velocity>>();
  const T ref = max_speed(speeds, Backend::scalar, 0, s.buf.size());
  CHECK(max_speed(speeds, Backend::simd, 0, s.buf.size()) == ref);
  CHECK(max_speed(speeds, Backend::simd, 3, s.buf.size() - 5) <= ref);
  T plain = 0;
  for (std::size_t i = 0; i < s.buf.size(); ++i) {
    T v2 = 0;
    for (int d = 0; d < Dim; ++d)
      v2 += s.buf.template span<field::Velocity>(d)[i] * s.buf.template span<field::Velocity>(d)[i];
    plain = std::max(plain, std::sqrt(v2));
  }
  CHECK(std::abs(double(ref) - double(plain)) <=
        4 * double(std::numeric_limits<T>::epsilon()) * double(plain));
}
} // namespace

TEST_CASE_TEMPLATE("SIMD driver == scalar driver (1e-12 double, 1e-5 float, normwise)", T, float,
                   double) {
  for (const auto shape : {KernelShape::cubic_spline, KernelShape::wendland_c2}) {
    compare_backends<T, 3>(false, shape);
    compare_backends<T, 3>(true, shape);
    compare_backends<T, 2>(false, shape);
    compare_backends<T, 2>(true, shape);
  }
}

TEST_CASE("a batch of bytes (phase tags) loads as the doubles of its bytes, every value and "
          "offset") {
  // The SIMD drivers read the phase tags through Consecutive, which widens bytes by its own
  // route for double batches (simd.hpp, widen_bytes); the oracle is the plain conversion.
  using B = xsimd::batch<double>;
  std::vector<std::uint8_t> bytes(256 + B::size);
  for (std::size_t i = 0; i < bytes.size(); ++i)
    bytes[i] = std::uint8_t((i * 167 + 13) % 256); // every value 0..255 within 256 entries
  const Consecutive<B> load;
  std::size_t mismatches = 0;
  for (std::size_t k = 0; k + B::size <= bytes.size(); ++k) {
    alignas(64) std::array<double, B::size> lanes;
    load(bytes.data(), k).store_aligned(lanes.data());
    for (std::size_t l = 0; l < B::size; ++l)
      mismatches += lanes[l] != double(bytes[k + l]);
  }
  CHECK(mismatches == 0);
}

TEST_CASE_TEMPLATE("sort, compute, unsort == compute on the unsorted particles (brute force)", T,
                   float, double) {
  // Particles in random order; the oracle is the O(N^2) summation density of that order.
  constexpr int Dim = 3;
  const T dx = T(0.02);
  auto set = bt::lattice<T, Dim>(10, dx, T(3) * dx, T(0.8), true, 5);
  std::shuffle(set.x.begin(), set.x.end(), std::mt19937(8));
  for (const auto shape : {KernelShape::cubic_spline, KernelShape::wendland_c2}) {
    CAPTURE(to_string(shape));
    ParticleBuffer<T, Dim> buf; // fresh each time: the rebuild below reorders it
    bt::fill(buf, set, dx);
    const auto kernel = SmoothingKernel<T, Dim>::from_spacing(dx, T(default_h_over_dx), shape);
    const std::size_t n = buf.size();
    std::vector<double> oracle(n, 0.0);
    const double len = double(set.grid.upper[0] - set.grid.lower[0]);
    for (std::size_t a = 0; a < n; ++a)
      for (std::size_t b = 0; b < n; ++b) {
        double r2 = 0;
        for (int d = 0; d < Dim; ++d) {
          double x = double(set.x[a][d]) - double(set.x[b][d]);
          x -= len * std::round(x / len); // minimum image (box is 3 supports wide)
          r2 += x * x;
        }
        oracle[a] += double(buf.template span<field::Mass>()[b]) * double(kernel(T(r2)).w);
      }
    CellList<T, Dim> cells(set.grid);
    cells.rebuild(buf);
    for (auto backend : {Backend::scalar, Backend::simd}) {
      auto view = buf.template view<In<field::Position>, In<field::Mass>, Out<field::Density>>();
      summation_density(cells, kernel, view, backend, all_cells(cells));
      // unsort through the stable ids (= original indices)
      const double tol = std::is_same_v<T, double> ? 1e-12 : 1e-5;
      for (std::size_t k = 0; k < n; ++k) {
        const auto orig = buf.template span<field::Id>()[k];
        REQUIRE(std::abs(double(buf.template span<field::Density>()[k]) - oracle[orig]) <
                tol * oracle[orig]);
      }
    }
  }
}

TEST_CASE("passes refuse a stale cell list, a short view and a bad block") {
  System<double, 3> s(bt::lattice<double, 3>(6, 0.1, 0.3, 0.2), 0.1);
  auto view = s.density_view();
  const auto all = all_cells(s.cells);
  CHECK_NOTHROW(summation_density(s.cells, s.kernel, view, Backend::simd, all));
  std::vector<std::uint32_t> rev(s.buf.size());
  std::iota(rev.rbegin(), rev.rend(), 0u);
  s.buf.apply(Permutation(rev));
  // a view taken before the reorder, and a fresh view, are both refused
  CHECK_THROWS_AS(summation_density(s.cells, s.kernel, view, Backend::simd, all), StaleView);
  CHECK_THROWS_AS(summation_density(s.cells, s.kernel, s.density_view(), Backend::scalar, all),
                  StaleCellList);
  s.cells.rebuild(s.buf);
  CHECK_THROWS_AS(summation_density(s.cells, s.kernel, s.density_view(), Backend::simd,
                                    CellBlock{0, s.cells.cell_count() + 1}),
                  std::out_of_range);
}

TEST_CASE("a host code runs a pass on its own, unpadded arrays") {
  // 2D lattice in plain std::vectors, sorted by the cell list's permutation, as a host would.
  const double dx = 0.1;
  auto set = bt::lattice<double, 2>(23, dx, 3 * dx, 0.3);
  const std::size_t n = set.x.size();
  std::vector<double> x(n), y(n), m(n, 1000 * dx * dx), rho(n);
  for (std::size_t i = 0; i < n; ++i)
    x[i] = set.x[i][0], y[i] = set.x[i][1];
  CellList<double, 2> cells(set.grid);
  const Permutation& p = cells.sort({std::span(x), std::span(y)});
  std::vector<double> tmp(n);
  for (auto* v : {&x, &y}) {
    p.apply(std::span<const double>(*v), std::span<double>(tmp));
    v->swap(tmp);
  }
  const std::uint64_t host_generation = 1;
  cells.commit(host_generation);
  DensityView<double, 2> view(n, host_generation);
  view.bind<field::Position>(0, x.data()).bind<field::Position>(1, y.data());
  view.bind<field::Mass>(0, m.data()).bind<field::Density>(0, rho.data());
  const auto kernel = SmoothingKernel<double, 2>::from_spacing(dx);
  summation_density(cells, kernel, view, Backend::simd, all_cells(cells));
  std::vector<double> ref(n);
  view.bind<field::Density>(0, ref.data());
  summation_density(cells, kernel, view, Backend::scalar, all_cells(cells));
  for (std::size_t i = 0; i < n; ++i)
    REQUIRE(rho[i] == doctest::Approx(ref[i]).epsilon(1e-12));
}
