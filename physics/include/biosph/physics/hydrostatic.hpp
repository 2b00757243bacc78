#pragma once
// The hydrostatic start (MODEL.md sec. 6): p(x) = rho_f |g| (top - height(x)), height along -g,
// top the highest fluid particle plus dx/2. The fluid may start at the density of that
// pressure (in a channel closed by a plate this also fixes the fluid's mass: started at rho0,
// its mean pressure would stay zero, p = 0 at mid-depth), and every solid particle may take it
// as its reference pressure p_ref, so that a block as dense as the fluid starts in balance.
//
// p_ref is the pressure of the fluid at rest at the particle's *current* position, not at the
// one it started from (SolidAmbientPressure re-evaluates it every step). A biofilm is soaked
// in the fluid, so the fluid's pressure field is a load that does not move with the solid
// (Terzaghi's effective stress). Tied to the particles instead, p_ref(X) turns with the
// material as the block bends, its gradient no longer balances gravity, and a neutrally buoyant
// block tilted by theta feels a body force rho g sin(theta) across it (docs/fsi.md; the test
// "a free block as dense as the fluid, turned a quarter over").

#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/physics/fluid.hpp"
#include "biosph/physics/hydrostatic_field.hpp"
#include "biosph/physics/stage.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

namespace biosph::physics {

template <int Dim>
struct HydrostaticStart {
  std::array<double, Dim> gravity{}; ///< [m/s^2]; nothing happens without gravity
  double dx = 0;                     ///< particle spacing [m]
  bool fluid_density = false;        ///< fluid: rho from p by the inverse Tait law, m = rho dx^Dim
  bool reference_pressure = false;   ///< solid: p_ref = p
};

/// p_ref of every solid particle from the fluid's field at rest (MODEL.md sec. 6).
template <kernels::Real T, int Dim>
void set_reference_pressure(kernels::ParticleBuffer<T, Dim>& buf,
                            const HydrostaticField<Dim>& field) {
  namespace f = physics::field;
  const auto phase = buf.template span<f::PhaseTag>();
  const auto p_ref = buf.template span<f::ReferencePressure>();
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (phase[i] == std::uint8_t(kernels::Phase::biofilm)) {
      std::array<double, Dim> x;
      for (int a = 0; a < Dim; ++a)
        x[a] = double(buf.template span<f::Position>(a)[i]);
      p_ref[i] = T(field.at(x));
    }
}

/// Sets what `start` asks for and returns the field it used (none without gravity or fluid).
template <kernels::Real T, int Dim>
std::optional<HydrostaticField<Dim>> hydrostatic_start(kernels::ParticleBuffer<T, Dim>& buf,
                                                       const FluidParams& fluid,
                                                       const HydrostaticStart<Dim>& start) {
  namespace f = physics::field;
  HydrostaticField<Dim> field{start.gravity, fluid.rho0, 0};
  if (field.g() == 0)
    return std::nullopt;
  const auto phase = buf.template span<f::PhaseTag>();
  auto position = [&](std::size_t i) {
    std::array<double, Dim> x;
    for (int a = 0; a < Dim; ++a)
      x[a] = double(buf.template span<f::Position>(a)[i]);
    return x;
  };
  field.top = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (phase[i] == std::uint8_t(kernels::Phase::fluid))
      field.top = std::max(field.top, field.height(position(i)) + start.dx / 2);
  if (!std::isfinite(field.top))
    return std::nullopt; // no fluid
  const double volume = std::pow(start.dx, Dim);
  for (std::size_t i = 0; i < buf.size(); ++i) {
    const double p = field.at(position(i));
    if (start.fluid_density && phase[i] == std::uint8_t(kernels::Phase::fluid)) {
      const double rho = fluid.rho0 * std::pow(1 + p / fluid.b(), 1 / fluid.gamma);
      buf.template span<f::Density>()[i] = T(rho);
      buf.template span<f::Mass>()[i] = T(rho * volume);
      buf.template span<f::Pressure>()[i] = T(p);
    }
  }
  if (start.reference_pressure)
    set_reference_pressure(buf, field);
  return field;
}

/// p_ref of every solid particle re-evaluated at its current position (a state stage, before
/// the solid's equation of state; see the head of this file for why).
template <kernels::Real T, int Dim>
struct SolidAmbientPressure {
  using view_type =
      kernels::View<T, Dim, In<fld::Position>, In<fld::PhaseTag>, Out<fld::ReferencePressure>>;
  static constexpr const char* name = "solid_ambient_pressure";
  static constexpr Granularity granularity = Granularity::particles;
  HydrostaticField<Dim> field;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    T* p_ref = v.template get<fld::ReferencePressure>();
    for (std::size_t i = first; i < last; ++i)
      if (phase[i] == std::uint8_t(kernels::Phase::biofilm)) {
        std::array<T, Dim> x;
        for (int a = 0; a < Dim; ++a)
          x[a] = v.template get<fld::Position>(a)[i];
        p_ref[i] = T(field.at(x));
      }
  }
};

} // namespace biosph::physics
