#include "biosph/kernels/particle_buffer.hpp"
#include "support/test_fields.hpp"

#include <doctest/doctest.h>

#include <cstdint>
#include <numeric>

using namespace biosph::kernels;

TEST_CASE_TEMPLATE("buffer: every field is aligned, padded and permuted together", T, float,
                   double) {
  ParticleBuffer<T, 3> buf(37);
  CHECK(buf.size() == 37);
  auto x = buf.template span<field::Position>(2);
  auto s = buf.template span<biosph::test_field::Tensor>(5);
  auto id = buf.template span<field::Id>();
  auto phase = buf.template span<field::PhaseTag>();
  CHECK(reinterpret_cast<std::uintptr_t>(x.data()) % 64 == 0);
  CHECK(reinterpret_cast<std::uintptr_t>(phase.data()) % 64 == 0);
  for (std::size_t k = 0; k < 37; ++k) {
    x[k] = T(k);
    s[k] = T(2 * k);
    id[k] = 100 + k;
    phase[k] = std::uint8_t(k % 4);
  }
  std::vector<std::uint32_t> src(37);
  std::iota(src.rbegin(), src.rend(), 0u); // reverse
  const auto before = buf.generation();
  buf.apply(Permutation(src));
  CHECK(buf.generation() == before + 1);
  x = buf.template span<field::Position>(2);
  s = buf.template span<biosph::test_field::Tensor>(5);
  id = buf.template span<field::Id>();
  phase = buf.template span<field::PhaseTag>();
  for (std::size_t k = 0; k < 37; ++k) {
    CHECK(x[k] == T(36 - k));
    CHECK(s[k] == T(2 * (36 - k)));
    CHECK(id[k] == 100 + 36 - k);
    CHECK(phase[k] == std::uint8_t((36 - k) % 4));
  }
  // The identity leaves the order, and so the generation, alone.
  std::vector<std::uint32_t> same(37);
  std::iota(same.begin(), same.end(), 0u);
  const auto g = buf.generation();
  buf.apply(Permutation(same));
  CHECK(buf.generation() == g);
}

TEST_CASE("buffer: component counts follow the dimension") {
  CHECK(field::Position::components(2) == 2);
  using Tensor = biosph::test_field::Tensor;
  CHECK(Tensor::components(2) == 4); // xx yy xy zz (plane strain keeps S_zz)
  CHECK(Tensor::components(3) == 6);
  CHECK(field::VelocityGradient::components(3) == 9);
  ParticleBuffer<double, 2> b(3);
  CHECK_THROWS_AS(b.apply(Permutation({0, 1})), std::invalid_argument);
}

TEST_CASE("buffer: a field it did not hold is added on request, zero or as its tag starts it, "
          "and moves with the rest") {
  namespace tf = biosph::test_field;
  ParticleBuffer<double, 2> buf(5);
  CHECK(buf.has<field::Position>());
  CHECK_FALSE(buf.has<tf::Scalar>());
  const auto& const_buf = buf;
  CHECK_THROWS_WITH_AS(const_buf.span<tf::Scalar>(), doctest::Contains("test_scalar"),
                       MissingField);
  for (std::size_t i = 0; i < 5; ++i)
    for (int a = 0; a < 2; ++a)
      buf.span<field::Position>(a)[i] = double(10 * i + a);
  const auto x0 = buf.span<field::Position>(0).data();
  const auto generation = buf.generation();
  buf.add<tf::Scalar>();
  buf.add<tf::Copied>();
  buf.add<tf::Identity>();
  // adding moves no array and keeps views valid
  CHECK(buf.span<field::Position>(0).data() == x0);
  CHECK(buf.generation() == generation);
  CHECK(buf.fields().size() == 10 + 3);
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK(buf.span<tf::Scalar>()[i] == 0.0);
    CHECK(buf.span<tf::Copied>(1)[i] == buf.span<field::Position>(1)[i]);
    CHECK(buf.span<tf::Identity>(0)[i] == 1.0); // xx
    CHECK(buf.span<tf::Identity>(1)[i] == 0.0); // xy
    CHECK(buf.span<tf::Identity>(3)[i] == 1.0); // yy
    buf.span<tf::Scalar>()[i] = double(i);
  }
  buf.apply(Permutation({4, 3, 2, 1, 0}));
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK(buf.span<tf::Scalar>()[i] == double(4 - i));
    CHECK(buf.span<tf::Copied>(0)[i] == buf.span<field::Position>(0)[i]);
  }
  // a copy is deep, and new particles start the copied fields afresh
  ParticleBuffer<double, 2> copy = buf;
  copy.span<tf::Scalar>()[0] = -1;
  CHECK(buf.span<tf::Scalar>()[0] == 4.0);
  copy.resize(0);
  copy.resize(2);
  copy.span<field::Position>(0)[1] = 7;
  copy.start_fields();
  CHECK(copy.span<tf::Copied>(0)[1] == 7.0);
  CHECK(copy.span<tf::Identity>(3)[1] == 1.0);
  CHECK(copy.span<tf::Scalar>()[1] == 0.0);
  // the core fields in 2D double: 10 reals, phase and flags a byte each, the id 8 bytes;
  // then the three added fields
  CHECK(buf.bytes_per_particle() == 10 * 8 + 1 + 1 + 8 + (1 + 2 + 4) * 8);
}

TEST_CASE("permutation: rejects non-bijections, inverts, applies") {
  CHECK_THROWS_AS(Permutation({0, 0, 1}), std::invalid_argument);
  CHECK_THROWS_AS(Permutation({0, 3, 1}), std::invalid_argument);
  const Permutation p({2, 0, 1});
  const Permutation q = p.inverse();
  const std::vector<int> a{10, 20, 30};
  std::vector<int> b(3), c(3);
  p.apply(std::span<const int>(a), std::span<int>(b));
  CHECK(b == std::vector<int>{30, 10, 20});
  q.apply(std::span<const int>(b), std::span<int>(c));
  CHECK(c == a);
}

TEST_CASE("view: host arrays, const inputs, unbound fields reported") {
  std::vector<double> x(4), y(4), m(4, 1.0), rho(4);
  View<double, 2, In<field::Position>, In<field::Mass>, Out<field::Density>> v(4, 0);
  v.bind<field::Position>(0, x.data()).bind<field::Position>(1, y.data());
  v.bind<field::Mass>(0, m.data());
  CHECK_THROWS_WITH_AS(v.validate(), doctest::Contains("density"), std::invalid_argument);
  v.bind<field::Density>(0, rho.data());
  CHECK_NOTHROW(v.validate());
  static_assert(std::is_same_v<decltype(v.get<field::Mass>()), const double*>);
  static_assert(std::is_same_v<decltype(v.get<field::Density>()), double*>);
  CHECK_THROWS_AS(v.bind<field::Position>(2, x.data()), std::out_of_range);
}
