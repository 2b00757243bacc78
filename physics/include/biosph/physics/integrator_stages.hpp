#pragma once
// The stages of the velocity-Verlet scheme (MODEL.md sec. 10, the paper's Eqs. 35-39):
//   v^{n+1/2} = v^n + dt/2 a^n              HalfKick
//   r^{n+1/2} = r^n + dt/2 v^{n+1/2}        HalfDrift
//   (rates at n+1/2: continuity, stress rate, nutrient rate -- the physics stages)
//   f^{n+1}   = f^n + dt (df/dt)^{n+1/2}    RateUpdate<Value, Rate> for rho, S, C
//   r^{n+1}   = r^{n+1/2} + dt/2 v^{n+1/2}  HalfDrift
//   (a^{n+1}: BodyForce, then the force stages add to it)
//   v^{n+1}   = v^{n+1/2} + dt/2 a^{n+1}    HalfKick
// A sub-cycled solid (VelocityVerlet::Settings::sub_cycle_solid) takes the fluid's force as
// InterfaceKick at the fluid's step and runs the scheme above on its own particles (Movers).
// Each is per particle: it touches only the particles of the cells it is given.

#include "biosph/physics/fields.hpp"
#include "biosph/physics/hydrostatic_field.hpp"
#include "biosph/physics/stage.hpp"

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <numbers>
#include <optional>

namespace biosph::physics {

namespace fld = physics::field;
using kernels::In;
using kernels::Out;

/// Which particles a kick, drift, update or body force moves. With the solid sub-cycled
/// (VelocityVerlet::Settings::sub_cycle_solid) the solid's particles take their own, shorter
/// steps and the fluid's step leaves them alone; otherwise every stage moves all particles.
enum class Movers : std::uint8_t { all, solid, not_solid };

/// Calls f(i) for the particles of [first, last) that `movers` selects.
template <class F>
void for_movers(Movers movers, const std::uint8_t* phase, std::size_t first, std::size_t last,
                F&& f) {
  constexpr auto solid = std::uint8_t(kernels::Phase::biofilm);
  switch (movers) {
  case Movers::all:
    for (std::size_t i = first; i < last; ++i)
      f(i);
    break;
  case Movers::solid:
    for (std::size_t i = first; i < last; ++i)
      if (phase[i] == solid)
        f(i);
    break;
  case Movers::not_solid:
    for (std::size_t i = first; i < last; ++i)
      if (phase[i] != solid)
        f(i);
    break;
  }
}

/// value += factor * rate, every component, for the particles of `block` that `movers`
/// selects: the one loop of the kicks, drifts and updates below.
template <class ValueTag, class RateTag, class View, class Cells>
void advance(const View& v, const Cells& cells, CellBlock block, double factor, Movers movers) {
  using T = typename View::real_type;
  const auto [first, last] = particle_range(cells, block);
  const T f = T(factor);
  for (int c = 0; c < ValueTag::components(View::dim); ++c) {
    const T* rate = v.template get<RateTag>(c);
    T* value = v.template get<ValueTag>(c);
    for_movers(movers, v.template get<fld::PhaseTag>(), first, last,
               [&](std::size_t i) { value[i] += f * rate[i]; });
  }
}

/// v += dt/2 a (Eqs. 35, 39).
template <kernels::Real T, int Dim>
struct HalfKick {
  using view_type =
      kernels::View<T, Dim, In<fld::Acceleration>, In<fld::PhaseTag>, Out<fld::Velocity>>;
  static constexpr const char* name = "half_kick";
  static constexpr Granularity granularity = Granularity::particles;
  Movers movers = Movers::all;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    advance<fld::Velocity, fld::Acceleration>(v, cells, block, 0.5 * info.dt, movers);
  }
};

/// v += dt/2 a_fs for the solid's particles: the fluid's force on a sub-cycled solid, given at
/// the fluid's step as the fluid's own half kicks are, so that fluid and solid take equal and
/// opposite impulses (the outer level of r-RESPA, Tuckerman, Berne & Martyna 1992).
template <kernels::Real T, int Dim>
struct InterfaceKick {
  using view_type =
      kernels::View<T, Dim, In<fld::InterfaceAcceleration>, In<fld::PhaseTag>, Out<fld::Velocity>>;
  static constexpr const char* name = "interface_kick";
  static constexpr Granularity granularity = Granularity::particles;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    advance<fld::Velocity, fld::InterfaceAcceleration>(v, cells, block, 0.5 * info.dt,
                                                       Movers::solid);
  }
};

/// r += dt/2 v (Eqs. 36, 38).
template <kernels::Real T, int Dim>
struct HalfDrift {
  using view_type = kernels::View<T, Dim, In<fld::Velocity>, In<fld::PhaseTag>, Out<fld::Position>>;
  static constexpr const char* name = "half_drift";
  static constexpr Granularity granularity = Granularity::particles;
  Movers movers = Movers::all;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    advance<fld::Position, fld::Velocity>(v, cells, block, 0.5 * info.dt, movers);
  }
};

/// f += dt df/dt for every component (Eq. 37: density, deviatoric stress, nutrient).
template <kernels::Real T, int Dim, class ValueTag, class RateTag>
struct RateUpdate {
  using view_type = kernels::View<T, Dim, In<RateTag>, In<fld::PhaseTag>, Out<ValueTag>>;
  static constexpr const char* name = ValueTag::name;
  static constexpr Granularity granularity = Granularity::particles;
  Movers movers = Movers::all;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    advance<ValueTag, RateTag>(v, cells, block, info.dt, movers);
  }
};

template <kernels::Real T, int Dim>
using DensityUpdate = RateUpdate<T, Dim, fld::Density, fld::DensityRate>;
template <kernels::Real T, int Dim>
using StressUpdate = RateUpdate<T, Dim, fld::Stress, fld::StressRate>;

/// a = g for particles that move freely, starting the acceleration of a step (the force
/// stages then add theirs); a wall keeps its prescribed acceleration. g may be ramped in as in
/// Adami, Hu & Adams (2012): g(t) = g 0.5 (sin((-0.5 + t/t_d) pi) + 1) for t < t_d.
/// Under the hydrostatic split (hydrostatic_field.hpp) the weight the fluid's pressure p_h
/// carries comes off: a = g - (rho_f / rho) g_gravity, zero for a particle as dense as the fluid.
/// With `damping` zeta > 0 every free particle also takes -zeta v (v of the half step): a
/// dynamic relaxation that settles a case under a steady load faster (not in MODEL.md). At rest
/// v = 0, so the static state is the undamped one; momentum is not conserved while it acts.
template <kernels::Real T, int Dim>
struct BodyForce {
  using view_type = kernels::View<T, Dim, In<fld::Density>, In<fld::Velocity>, In<fld::PhaseTag>,
                                  Out<fld::Acceleration>>;
  static constexpr const char* name = "body_force";
  static constexpr Granularity granularity = Granularity::particles;
  std::array<T, Dim> g{};                     ///< gravity plus a uniform driving force [m/s^2]
  double ramp_time = 0;                       ///< t_d [s]; 0: full g from the start
  std::optional<HydrostaticField<Dim>> split; ///< the hydrostatic split's p_h, if on
  /// What a solid particle feels of StepInfo::drive: a flux drive stands for a mean pressure
  /// gradient, which pushes on a body's volume, so a solid of density rho_s takes
  /// rho_f / rho_s of the fluid's acceleration (1 when there is no fluid).
  double solid_drive_scale = 1;
  T damping = 0;               ///< zeta [1/s]
  Movers movers = Movers::all; ///< which particles' acceleration this stage starts

  /// Fraction of g applied at time t.
  double ramp(double t) const {
    if (ramp_time <= 0 || t >= ramp_time)
      return 1;
    return 0.5 * (std::sin((-0.5 + t / ramp_time) * std::numbers::pi) + 1);
  }
  /// What the hydrostatic split subtracts at time t (nothing without it).
  PressureReference<Dim> reference(double t) const { return {split, ramp(t)}; }
  /// The body force on a particle of `phase` at the end of the step, for stages that need g
  /// itself (Eq. 28's wall extrapolation): the ramped g plus the step's drive.
  std::array<T, Dim> at(const StepInfo& info, kernels::Phase phase = kernels::Phase::fluid) const {
    std::array<T, Dim> g_t = g;
    const double f = ramp(info.time + info.dt);
    const double drive_scale = phase == kernels::Phase::biofilm ? solid_drive_scale : 1.0;
    for (int d = 0; d < Dim; ++d)
      g_t[d] = T(f * double(g[d]) + drive_scale * info.drive[d]);
    return g_t;
  }
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    const auto [first, last] = particle_range(cells, block);
    const double t = info.time + info.dt; // the force at the end of the step
    const auto g_fluid = at(info), g_solid = at(info, kernels::Phase::biofilm);
    const auto reference = this->reference(t);
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    const T* rho = v.template get<fld::Density>();
    for (int d = 0; d < Dim; ++d) {
      T* a = v.template get<fld::Acceleration>(d);
      const T* vel = v.template get<fld::Velocity>(d);
      // rho_h g_h; without the split the density is not read (a particle set for the
      // integrator alone may have none).
      const T weight_h = T(reference.density() * reference.gravity()[d]);
      for_movers(movers, phase, first, last, [&](std::size_t i) {
        if (phase[i] == std::uint8_t(kernels::Phase::wall))
          return;
        const T g_i = phase[i] == std::uint8_t(kernels::Phase::biofilm) ? g_solid[d] : g_fluid[d];
        a[i] = (reference ? g_i - weight_h / rho[i] : g_i) - damping * vel[i];
      });
    }
  }
};

} // namespace biosph::physics
