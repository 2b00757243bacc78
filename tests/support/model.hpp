#pragma once
// Models for the tests: graph::Model from a box, a spacing and the modules' parameters, as a
// case file would give them.

#include "biosph/graph/model.hpp"

#include <array>
#include <memory>

namespace biosph::test {

/// A box as a physics::Domain (a grid's lower, upper and periodic axes; its cutoff is the
/// model's).
template <class T, int Dim>
physics::Domain domain_of(const kernels::GridSpec<T, Dim>& box) {
  physics::Domain d;
  for (int a = 0; a < Dim; ++a) {
    d.lower[std::size_t(a)] = double(box.lower[a]);
    d.upper[std::size_t(a)] = double(box.upper[a]);
    d.periodic[std::size_t(a)] = box.periodic[a];
  }
  return d;
}

/// What a case's [resolution], [domain], [forces] and run.skin give a model.
template <class T, int Dim>
graph::ModelSetup
setup(double dx, const kernels::GridSpec<T, Dim>& box, const physics::Forces& forces = {},
      kernels::KernelShape shape = kernels::KernelShape::cubic_spline, double skin_in_dx = 0.1) {
  graph::ModelSetup s;
  s.resolution.dx = dx;
  s.resolution.kernel = shape;
  s.domain = domain_of(box);
  s.forces = forces;
  s.skin = skin_in_dx;
  return s;
}

/// Gravity or a driving force of Dim components.
inline physics::Forces gravity(std::array<double, 3> g, double ramp_time = 0) {
  physics::Forces f;
  f.gravity = g;
  f.ramp_time = ramp_time;
  return f;
}
inline physics::Forces driving(std::array<double, 3> a) {
  physics::Forces f;
  f.body_force = a;
  return f;
}

} // namespace biosph::test

namespace biosph::test {

/// What a test sets before it builds a model: the setup and the modules' parameters, with the
/// fluid, the solid and their interface switched on or off.
template <class T, int Dim>
struct ModelSpec {
  graph::ModelSetup setup;
  physics::Modules modules;

  physics::FluidParams& fluid() { return modules.template get<physics::FluidModule>().params; }
  physics::SolidParams& solid() { return modules.template get<physics::SolidModule>().params; }
  physics::InterfaceParams& interface() {
    return modules.template get<physics::InterfaceModule>().params;
  }
  /// Runs the fluid, the solid, and their interface where both run.
  ModelSpec& running(bool fluid, bool solid) {
    modules.template set_enabled<physics::FluidModule>(fluid);
    modules.template set_enabled<physics::SolidModule>(solid);
    modules.template set_enabled<physics::InterfaceModule>(fluid && solid);
    return *this;
  }
  std::unique_ptr<graph::Model<T, Dim>> build() const {
    return std::make_unique<graph::Model<T, Dim>>(setup, modules);
  }
};

} // namespace biosph::test
