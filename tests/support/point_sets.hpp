#pragma once
// Point sets for the kernel tests: lattices, jittered lattices, a dense colony in an empty box,
// periodic boxes. Deterministic (fixed seeds) so a failure reproduces.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/particle_buffer.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace biosph::test {

using namespace biosph::kernels;

template <class T, int Dim>
struct PointSet {
  std::vector<std::array<T, Dim>> x;
  GridSpec<T, Dim> grid;
};

/// n^Dim lattice points with spacing dx, centred in cells (i + 0.5) dx; the box is the lattice
/// plus `margin` on every side. jitter is a fraction of dx (uniform in +-jitter/2... per axis).
template <class T, int Dim>
PointSet<T, Dim> lattice(int n, T dx, T cutoff, T jitter = 0, bool periodic = false,
                         std::uint32_t seed = 7, T margin = 0) {
  PointSet<T, Dim> s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::array<int, Dim> i{};
  const int total = int(std::pow(n, Dim));
  for (int k = 0; k < total; ++k) {
    for (int a = 0, rest = k; a < Dim; ++a, rest /= n)
      i[a] = rest % n;
    std::array<T, Dim> p;
    for (int a = 0; a < Dim; ++a)
      p[a] = T((i[a] + 0.5 + double(jitter) * u(rng)) * double(dx));
    s.x.push_back(p);
  }
  for (int a = 0; a < Dim; ++a) {
    s.grid.lower[a] = -margin;
    s.grid.upper[a] = T(n) * dx + margin;
    s.grid.periodic[a] = periodic;
  }
  s.grid.cutoff = cutoff;
  return s;
}

/// `count` points normally distributed (sd `spread`) around the centre of an empty box of
/// edge `box`: a dense colony, most cells empty.
template <class T, int Dim>
PointSet<T, Dim> colony(int count, T box, T spread, T cutoff, std::uint32_t seed = 11) {
  PointSet<T, Dim> s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, double(spread));
  for (int k = 0; k < count; ++k) {
    std::array<T, Dim> p;
    for (int a = 0; a < Dim; ++a)
      p[a] = T(0.5 * double(box) + g(rng));
    s.x.push_back(p);
  }
  for (int a = 0; a < Dim; ++a) {
    s.grid.lower[a] = 0;
    s.grid.upper[a] = box;
  }
  s.grid.cutoff = cutoff;
  return s;
}

/// Loads the points into a buffer, with mass m = rho0 dx^Dim, density rho0 and the given
/// velocity field; the stable id is the original index.
template <class T, int Dim, class VelocityField>
void fill(ParticleBuffer<T, Dim>& buf, const PointSet<T, Dim>& s, T dx, T rho0,
          VelocityField&& velocity) {
  buf.resize(s.x.size());
  const T m = rho0 * T(std::pow(double(dx), Dim));
  for (std::size_t k = 0; k < s.x.size(); ++k) {
    const auto v = velocity(s.x[k]);
    for (int a = 0; a < Dim; ++a) {
      buf.template span<field::Position>(a)[k] = s.x[k][a];
      buf.template span<field::Velocity>(a)[k] = v[a];
    }
    buf.template span<field::Mass>()[k] = m;
    buf.template span<field::Density>()[k] = rho0;
    buf.template span<field::Id>()[k] = k;
  }
}

template <class T, int Dim>
void fill(ParticleBuffer<T, Dim>& buf, const PointSet<T, Dim>& s, T dx, T rho0 = 1000) {
  fill(buf, s, dx, rho0, [](const std::array<T, Dim>&) { return std::array<T, Dim>{}; });
}

} // namespace biosph::test
