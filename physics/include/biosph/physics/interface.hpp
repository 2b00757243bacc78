#pragma once
// The fluid's force on the solid (MODEL.md sec. 7). Interface solids are the solid particles
// with a fluid particle in their support; the wall extrapolation finds them every step (a
// solid with no fluid neighbour gets no p_w) and gives them p_w, rho_w, v_w as a moving wall.
// The force on each is the exact opposite of the pair forces it exerts on its fluid neighbours
// in fluid_momentum (pressure, and the Morris viscous part behind a switch):
//   a_s += -(1/m_s) sum_f m_f a_{f<-s}
//        = (m_w/m_s) sum_f m_f [ -(p_w/rho_w^2 + p_f/rho_f^2) F r_sf
//                                + 2 mu F r^2 (v_w - v_f) / (rho_w rho_f (r^2 + eps)) ]
// with the solid's fluid-side mass m_w = rho_f0 V_s, so m_w/m_s = rho_f0/rho_s. Summed with
// the fluid's own sums, total momentum is conserved to round-off.

#include "biosph/physics/fluid.hpp"

namespace biosph::physics {

template <kernels::Real T, int Dim>
struct InterfaceForce {
  static constexpr int terms = Dim;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::gradient;
  FluidFacing<T> facing; ///< m, rho, p of both sides as the fluid sees them
  std::array<const T*, Dim> mirror_velocity;
  std::array<T*, Dim> acceleration;
  T two_mu; ///< 2 mu_f, or 0 with the viscous coupling switched off [Pa s]
  T eps;    ///< 0.01 h^2 [m^2]

  /// The wall extrapolation's flag::fluid_interface, set this step on the solid particles with
  /// a fluid particle inside their support (the same phase test and support as here).
  const std::uint8_t* flags = nullptr;
  bool replace = false; ///< a = the force (its own field) rather than a += the force

  /// Solid particles of the interface: a solid without a fluid neighbour takes no force, so its
  /// stencil is not walked (the inside of a block). Where the force replaces the target field,
  /// every solid particle is visited, so that each gets its zero.
  bool wants(std::size_t a) const {
    return facing.phase[a] == std::uint8_t(kernels::Phase::biofilm) &&
           (replace || (flags[a] & kernels::flag::fluid_interface));
  }
  /// Only fluid neighbours push: a batch without one is skipped (the inside of the block).
  template <class Ld>
  bool contributes_any(std::size_t k, const Ld& ld) const {
    return any_lane_of(facing.phase, k, ld, kernels::Phase::fluid);
  }
  template <class V>
  struct Side : FluidPairSide<V, Dim> {
    V fluid;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Side<V> s;
    static_cast<FluidPairSide<V, Dim>&>(s) =
        load_fluid_pair_side<Dim>(facing, mirror_velocity, k, ld);
    s.fluid = phase_weight(ld(facing.phase, k), kernels::Phase::fluid);
    return s;
  }
  template <class Ld>
  Side<typename Ld::value_type> load_own(std::size_t k, const Ld& ld) const {
    auto s = load(k, ld);
    add_own_terms<typename Ld::value_type, Dim>(s);
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    auto c = fluid_pair_acceleration(p, a, b, two_mu, eps);
    for (auto& x : c)
      x = b.fluid * x;
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    const T scale = T(facing.rest_density) / facing.density[a]; // m_w / m_s
    for (int d = 0; d < Dim; ++d)
      acceleration[d][a] = (replace ? T(0) : acceleration[d][a]) + scale * s[d];
  }
};

/// Target: Acceleration (the force adds to the solid's, one step for both), or
/// InterfaceAcceleration (the force kept apart for a sub-cycled solid: graph/integrator.hpp).
template <kernels::Real T, int Dim, class Target = fld::Acceleration>
using InterfaceView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Mass>, In<fld::Density>, In<fld::Pressure>,
                  In<fld::InterfaceDensity>, In<fld::InterfacePressure>, In<fld::MirrorVelocity>,
                  In<fld::PhaseTag>, In<fld::Flags>, Out<Target>>;

/// Adds the fluid's pressure (and, with `viscous`, viscous) force to the solids of `block`, or
/// with Target = InterfaceAcceleration sets that field to it.
template <kernels::Real T, int Dim, class Target>
void interface_force(const kernels::CellList<T, Dim>& cells,
                     const kernels::SmoothingKernel<T, Dim>& kernel,
                     const InterfaceView<T, Dim, Target>& view, const FluidParams& fluid,
                     bool viscous, kernels::Backend backend, CellBlock block);

template <kernels::Real T, int Dim, class Target = fld::Acceleration>
struct InterfaceForceStage {
  using view_type = InterfaceView<T, Dim, Target>;
  static constexpr const char* name = "interface_force";
  kernels::SmoothingKernel<T, Dim> kernel;
  FluidParams fluid;
  bool viscous = true; ///< MODEL.md sec. 7: the viscous part is on by default
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    interface_force(cells, kernel, v, fluid, viscous, backend, block);
  }
};

} // namespace biosph::physics
