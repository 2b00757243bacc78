#pragma once
// Weakly compressible fluid with Adami dummy-particle walls (MODEL.md secs. 5, 6, 7):
//   equation of state (Eq. 23, Tait, gamma = 7)   p = c0^2 rho0 / gamma ((rho/rho0)^gamma - 1)
//   momentum (Eqs. 14/15 with the erratum of sec. 5, sigma = -p I for the pressure part)
//     dv_a/dt = - sum_b m_b (p_a/rho_a^2 + p_b/rho_b^2) grad_a W_ab
//               + sum_b m_b (mu_a + mu_b) v_ab' (r_ab . grad_a W_ab) / (rho_a rho_b (r^2 + eps))
//               + g
//     with the Morris, Fox & Zhu (1997) viscous term (MODEL.md sec. 6 accepts it), eps = 0.01 h^2,
//     and v_ab' = v_a - v_w for a wall neighbour (its mirrored no-slip velocity, Eq. 25)
//   walls (Eqs. 25-28, with the erratum: the numerator of Eq. 25 is sum v_f W_wf)
//     p_w = (sum_f p_f W_wf + (g - a_w) . sum_f rho_f r_wf W_wf) / sum_f W_wf
//     v_w = 2 v_s - sum_f v_f W_wf / sum_f W_wf,   rho_w from p_w by the inverse Tait law
//     no fluid neighbour: p_w = 0, v_w = v_s, rho_w = rho0.
// A wall particle's Velocity is its own prescribed velocity v_s (the continuity equation and
// the drift use it); its Acceleration is its prescribed acceleration a_w (zero for a fixed or
// steadily moving wall); MirrorVelocity holds v_w for the viscous term.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/operators.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/hydrostatic_field.hpp"
#include "biosph/physics/integrator_stages.hpp"
#include "biosph/physics/schema.hpp"
#include "biosph/physics/stage.hpp"

#include <array>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace biosph::physics {

namespace fld = physics::field;
using kernels::In;
using kernels::Out;

/// How the viscous force is computed (MODEL.md sec. 6). `morris`: the Morris, Fox & Zhu (1997)
/// term for every pair, one pair pass. `stress`: S = 2 mu (D - tr(D)/3 I) from the velocity
/// gradient (Eqs. 19, 20) in the stress form of the momentum equation for fluid pairs, Morris
/// for fluid-wall pairs (walls carry no stress, sec. 7); one more pair pass per step.
enum class ViscousForm { morris, stress };

/// How the fluid starts (MODEL.md sec. 6; physics/hydrostatic.hpp).
enum class InitialPressure { zero, hydrostatic };

/// c0 = max(10 U_max, 10 sqrt(|g| H)) (MODEL.md sec. 6): Mach < 0.1 and a hydrostatic density
/// variation below about 1 %.
inline double sound_speed_for(double max_speed, double gravity, double depth) {
  return std::max(10 * max_speed, 10 * std::sqrt(std::abs(gravity) * depth));
}

/// Fluid material and numerics (SI units): the case file's [fluid].
struct FluidParams {
  double rho0 = 1000;              ///< reference density [kg/m^3]
  double dynamic_viscosity = 1e-3; ///< mu [Pa s]
  double sound_speed = 0;          ///< artificial sound speed c0 [m/s]; 0: sound_speed_for
  double max_speed = 0;            ///< the expected largest flow speed U, for c0 [m/s]
  double depth = 0;                ///< the fluid depth H, for c0 [m]
  double gamma = 7;                ///< Tait exponent (Eq. 23)
  ViscousForm viscous_form = ViscousForm::morris;
  InitialPressure initial_pressure = InitialPressure::zero;
  /// Solid particles take part as moving walls (MODEL.md sec. 7); set by the interface module.
  bool interface_solids = false;
  /// Eq. 28 for an interface solid uses its own lagged acceleration a_s; false drops it. For
  /// rho_s << rho_f the lag turns that term into a feedback of gain ~rho_f/rho_s (MODEL.md
  /// sec. 6), which this switch removes. Set by the interface module.
  bool interface_acceleration = true;

  double b() const { return sound_speed * sound_speed * rho0 / gamma; }
  double kinematic_viscosity() const { return dynamic_viscosity / rho0; }
  /// c0 as given, or derived from max_speed and depth under gravity |g|.
  double sound_speed_under(double gravity) const {
    return sound_speed > 0 ? sound_speed : sound_speed_for(max_speed, gravity, depth);
  }
  void validate() const {
    auto bad = [](const std::string& what) { throw std::invalid_argument("fluid: " + what); };
    if (!(rho0 > 0) || !std::isfinite(rho0))
      bad("reference density must be > 0, got " + std::to_string(rho0));
    if (!(sound_speed > 0) || !std::isfinite(sound_speed))
      bad("sound speed must be > 0, got " + std::to_string(sound_speed));
    if (!(gamma >= 1))
      bad("Tait exponent gamma must be >= 1, got " + std::to_string(gamma));
    if (!(dynamic_viscosity >= 0) || !std::isfinite(dynamic_viscosity))
      bad("dynamic viscosity must be >= 0, got " + std::to_string(dynamic_viscosity));
  }

  /// The case keys of [fluid] (docs/case-file.md).
  static const schema::Table<FluidParams>& table() {
    using namespace schema;
    static const Table<FluidParams> t{
        "fluid",
        {number("density", &FluidParams::rho0, positive(), "kg/m^3", "rest density rho0"),
         number("viscosity", &FluidParams::dynamic_viscosity, at_least(0), "Pa s",
                "dynamic viscosity mu"),
         zero_means(number("sound_speed", &FluidParams::sound_speed, at_least(0), "m/s",
                           "c0 of the Tait law; 0 derives it as max(10 U, 10 sqrt(g H)) from "
                           "`max_speed` and `depth` (MODEL.md sec. 6)"),
                    "derived"),
         number("max_speed", &FluidParams::max_speed, at_least(0), "m/s",
                "the expected largest flow speed U"),
         number("depth", &FluidParams::depth, at_least(0), "m", "the fluid depth H"),
         number("tait_exponent", &FluidParams::gamma, at_least(1), "",
                "gamma of the Tait law (Eq. 23)"),
         choice("viscous_form", &FluidParams::viscous_form, {"morris", "stress"},
                "MODEL.md sec. 6; docs/fluid.md compares them"),
         choice("initial_pressure", &FluidParams::initial_pressure, {"zero", "hydrostatic"},
                "`\"hydrostatic\"`: the fluid starts at the density of p = rho g (top - height), "
                "top = the highest fluid particle + dx/2 along -g. In a channel closed by a "
                "plate this also sets the fluid's mass, so that p = 0 at the plate (started at "
                "rho0 its mean pressure stays zero)")}};
    return t;
  }
};

/// Tait pressure (Eq. 23) of density rho, for a scalar or a batch.
template <class V>
V tait_pressure(const V& rho, const FluidParams& fluid) {
  using S = kernels::scalar_t<V>;
  const V x = rho * V(S(1 / fluid.rho0));
  const V x2 = x * x;
  const V xg = fluid.gamma == 7 ? x2 * x2 * x2 * x : kernels::pow(x, V(S(fluid.gamma)));
  return V(S(fluid.b())) * (xg - V(S(1)));
}

/// Pressure from density for fluid particles (Eq. 23), less f p_h(x) under the hydrostatic
/// split; other phases are left alone.
template <kernels::Real T, int Dim>
struct TaitEquationOfState {
  using view_type = kernels::View<T, Dim, In<fld::Position>, In<fld::Density>, In<fld::PhaseTag>,
                                  Out<fld::Pressure>>;
  static constexpr const char* name = "equation_of_state";
  static constexpr Granularity granularity = Granularity::particles;
  FluidParams fluid;
  BodyForce<T, Dim> body_force; ///< the run's: its ramp and split set what p_h takes off
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    const auto [first, last] = particle_range(cells, block);
    const T* rho = v.template get<fld::Density>();
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    const auto x = v.template get_all<fld::Position>();
    const auto reference = body_force.reference(info.time + info.dt);
    T* p = v.template get<fld::Pressure>();
    for (std::size_t i = first; i < last; ++i)
      if (phase[i] == std::uint8_t(kernels::Phase::fluid) ||
          phase[i] == std::uint8_t(kernels::Phase::detached))
        p[i] = T(double(tait_pressure(rho[i], fluid)) - reference.at(position_of(x, i)));
  }
};

/// rho_w from p_w by the inverse Tait law, argument clamped > 0 (MODEL.md sec. 7), for wall
/// particles; runs after the wall extrapolation so that the pair stage never writes a field it
/// reads. Under the hydrostatic split p_w is stored less f p_h(x), which comes back here.
template <kernels::Real T, int Dim>
struct WallDensity {
  using view_type =
      kernels::View<T, Dim, In<fld::Position>, In<fld::Pressure>, In<fld::InterfacePressure>,
                    In<fld::PhaseTag>, Out<fld::Density>, Out<fld::InterfaceDensity>>;
  static constexpr const char* name = "wall_density";
  static constexpr Granularity granularity = Granularity::particles;
  FluidParams fluid;
  BodyForce<T, Dim> body_force; ///< the run's: its ramp and split set what p_h gives back
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    const auto [first, last] = particle_range(cells, block);
    const auto x = v.template get_all<fld::Position>();
    const auto reference = body_force.reference(info.time + info.dt);
    const T* p = v.template get<fld::Pressure>();
    const T* p_interface = v.template get<fld::InterfacePressure>();
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    T* rho = v.template get<fld::Density>();
    T* rho_interface = v.template get<fld::InterfaceDensity>();
    const double b = fluid.b(), inv_gamma = 1 / fluid.gamma;
    auto inverse_tait = [&](T pw, std::size_t i) {
      const double p_full = double(pw) + reference.at(position_of(x, i));
      return T(fluid.rho0 * std::pow(std::max(1 + p_full / b, 1e-6), inv_gamma));
    };
    for (std::size_t i = first; i < last; ++i) {
      if (phase[i] == std::uint8_t(kernels::Phase::wall))
        rho[i] = inverse_tait(p[i], i);
      else if (fluid.interface_solids && phase[i] == std::uint8_t(kernels::Phase::biofilm))
        rho_interface[i] = inverse_tait(p_interface[i], i);
    }
  }
};

// --- Pair evaluators ---------------------------------------------------------------------------

/// What the fluid's sums see of a particle (MODEL.md sec. 7): a fluid or wall particle its own
/// mass, density and pressure; an interface solid its fluid-side mass m_w = rho_f0 V_s
/// (V_s = m_s / rho_s) and the extrapolated rho_w, p_w: a moving dummy wall. Without solids
/// (`solids` false) nothing is blended, so a fluid-only pair loop costs what it did.
template <kernels::Real T>
struct FluidFacing {
  const T* mass = nullptr;
  const T* density = nullptr;
  const T* pressure = nullptr;
  const std::uint8_t* phase = nullptr;
  const T* interface_density = nullptr;  ///< rho_w of solid particles (load() only)
  const T* interface_pressure = nullptr; ///< p_w of solid particles (load() only)
  double rest_density = 0;               ///< rho_f0 [kg/m^3]
  bool solids = false;                   ///< FluidParams::interface_solids

  template <class V>
  struct Values {
    V m, rho, p;
  };
  template <class Ld>
  auto is_solid(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    return ld(phase, k) == V(kernels::scalar_t<V>(kernels::Phase::biofilm));
  }
  /// m, or m_w for a solid (the continuity sum needs only this).
  template <class Ld>
  typename Ld::value_type mass_at(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    const V m = ld(mass, k);
    if (!solids)
      return m;
    // Most batches hold no solid particle: the branch saves them the division.
    const auto solid = is_solid(k, ld);
    if (!kernels::any_lane(solid))
      return m;
    using S = kernels::scalar_t<V>;
    return kernels::select(solid, V(S(rest_density)) * m / ld(density, k), m);
  }
  template <class Ld>
  Values<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Values<V> s{ld(mass, k), ld(density, k), ld(pressure, k)};
    if (!solids)
      return s;
    if (const auto solid = is_solid(k, ld); kernels::any_lane(solid)) { // as mass_at
      using S = kernels::scalar_t<V>;
      s.m = kernels::select(solid, V(S(rest_density)) * s.m / s.rho, s.m);
      s.rho = kernels::select(solid, ld(interface_density, k), s.rho);
      s.p = kernels::select(solid, ld(interface_pressure, k), s.p);
    }
    return s;
  }
};

/// Whether any lane of the particles at k (a scalar or a batch loader) is of phase `of`, or,
/// with `or_detached`, detached.
template <class Ld>
bool any_lane_of(const std::uint8_t* phase, std::size_t k, const Ld& ld, kernels::Phase of,
                 bool or_detached = false) {
  using V = typename Ld::value_type;
  using S = kernels::scalar_t<V>;
  const V p = ld(phase, k);
  const auto match = p == V(S(of));
  return or_detached ? kernels::any_lane(match || (p == V(S(kernels::Phase::detached))))
                     : kernels::any_lane(match);
}

/// Whether any lane at k is fluid or detached: the particles whose rate and acceleration the
/// fluid's passes sum.
template <class Ld>
bool any_fluid_lane(const std::uint8_t* phase, std::size_t k, const Ld& ld) {
  return any_lane_of(phase, k, ld, kernels::Phase::fluid, true);
}

/// One side of a fluid pair: what FluidFacing sees, and the velocity of the viscous term
/// (MirrorVelocity: v for fluid, v_w for walls and interface solids).
template <class V, int Dim>
struct FluidPairSide {
  V m, rho, p;
  std::array<V, Dim> v;
  V p_over_rho2{}, inv_rho{}; ///< p / rho^2 and 1 / rho of a (add_own_terms); unset for b
};
// Inlined by force: inside the pair drivers' blocks GCC left it a call, which returned the
// side through the stack (3.4 % of the momentum pass).
template <int Dim, class T, class Ld>
[[gnu::always_inline]] inline FluidPairSide<typename Ld::value_type, Dim>
load_fluid_pair_side(const FluidFacing<T>& facing, const std::array<const T*, Dim>& velocity,
                     std::size_t k, const Ld& ld) {
  const auto f = facing.load(k, ld);
  FluidPairSide<typename Ld::value_type, Dim> s{f.m, f.rho, f.p, {}};
  for (int d = 0; d < Dim; ++d)
    s.v[d] = ld(velocity[d], k);
  return s;
}
/// Adds to a's side the terms of a alone that fluid_pair_term reads (the evaluators' load_own).
template <class V, int Dim>
void add_own_terms(FluidPairSide<V, Dim>& s) {
  s.inv_rho = V(kernels::scalar_t<V>(1)) / s.rho;
  s.p_over_rho2 = s.p / (s.rho * s.rho);
}

/// The pair term g_ab of the momentum equation: pressure (sec. 5, the erratum's sign) plus the
/// Morris viscous term,
///   g_ab = -(p_a/rho_a^2 + p_b/rho_b^2) F r_ab + 2 mu F r^2 (v_a - v_b) / (rho_a rho_b (r^2+eps))
/// both over the one denominator rho_b^2 (r^2 + eps): a single division per batch (a's terms
/// p_a / rho_a^2 and 1 / rho_a come with a's side, add_own_terms). a gains m_b g_ab and b
/// gains -m_a g_ab (g_ab is odd in a, b: equal and opposite forces).
template <class V, int Dim, class Side, class T>
std::array<V, Dim> fluid_pair_term(const kernels::Pair<V, Dim>& p, const Side& a, const Side& b,
                                   T two_mu, T eps) {
  const V r2e = p.r2 + V(eps);
  const V inv = V(T(1)) / (b.rho * b.rho * r2e);
  const V pressure_term = V(T(0)) - p.f * (a.p_over_rho2 + b.p * r2e * inv);
  const V viscous = V(two_mu) * p.f * p.r2 * b.rho * inv * a.inv_rho;
  std::array<V, Dim> c;
  for (int d = 0; d < Dim; ++d)
    c[d] = pressure_term * p.r[d] + viscous * (a.v[d] - b.v[d]);
  return c;
}

/// The acceleration of a from b, m_b g_ab. The fluid momentum and the interface force
/// (interface.hpp) share it, so their pair forces cancel.
template <class V, int Dim, class Side, class T>
std::array<V, Dim> fluid_pair_acceleration(const kernels::Pair<V, Dim>& p, const Side& a,
                                           const Side& b, T two_mu, T eps) {
  auto c = fluid_pair_term(p, a, b, two_mu, eps);
  for (int d = 0; d < Dim; ++d)
    c[d] = b.m * c[d];
  return c;
}

/// Eq. 28 / 25 sums of a wall particle over its fluid neighbours. It writes only the wall's
/// Pressure and MirrorVelocity and reads neither: a fluid neighbour's pressure comes from its
/// density through the Tait law, so blocks on other threads never read what this one writes.
/// WallDensity then sets rho_w from p_w. Under the hydrostatic split p_w is stored less
/// f p_h(x_w): since p_h is linear, that is Eq. 28 over p' = p - f p_h with (rho_f - rho_h) g
/// in place of rho_f g.
template <kernels::Real T, int Dim>
struct WallSums {
  static constexpr int terms = 2 + 2 * Dim; // sum W, sum p W, sum rho r W (Dim), sum v W (Dim)
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::value;
  // Six sums: skipping batches with no neighbour inside takes the stage from 8.5 % to 7.6 %
  // of the example 3.1 step (bench_fsi, 1 thread, four alternations); the sums are the same,
  // as a skipped batch would add zeros.
  static constexpr bool skip_empty_batches = true;
  const T* density;
  std::array<const T*, Dim> velocity;
  const std::uint8_t* phase;
  // outputs and constants for store()
  T* wall_pressure;      ///< Pressure: p_w of a wall particle
  T* interface_pressure; ///< InterfacePressure: p_w of a solid particle
  std::uint8_t* flags;   ///< a solid's flag::fluid_interface bit
  std::array<T*, Dim> mirror_velocity;
  std::array<const T*, Dim> wall_acceleration; ///< a_w; a solid's own (lagged) acceleration
  /// A sub-cycled solid's acceleration from the fluid, kept apart from its own (zero when the
  /// solid is not sub-cycled): its a_s in Eq. 28 is the sum of the two.
  std::array<const T*, Dim> interface_acceleration;
  std::array<T, Dim> g;
  FluidParams fluid;
  std::array<const T*, Dim> position;
  PressureReference<Dim> reference; ///< the hydrostatic split's, at this step

  /// Walls, and with interface_solids every solid particle: those with a fluid neighbour are
  /// the interface (MODEL.md sec. 7), found afresh in every step.
  bool wants(std::size_t a) const {
    return phase[a] == std::uint8_t(kernels::Phase::wall) ||
           (fluid.interface_solids && phase[a] == std::uint8_t(kernels::Phase::biofilm));
  }

  /// Only fluid neighbours add: a batch of walls or solids is skipped (the solid's inside, most
  /// of a wall's stencil).
  template <class Ld>
  bool contributes_any(std::size_t k, const Ld& ld) const {
    return any_lane_of(phase, k, ld, kernels::Phase::fluid);
  }
  template <class V>
  struct Side {
    V rho, fluid;
    std::array<V, Dim> v;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Side<V> s{ld(density, k), phase_weight(ld(phase, k), kernels::Phase::fluid), {}};
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(velocity[d], k);
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>&,
                                  const Side<V>& b) const {
    std::array<V, terms> c;
    const V w = b.fluid * p.w;
    c[0] = w;
    c[1] = tait_pressure(b.rho, fluid) * w;
    for (int d = 0; d < Dim; ++d) {
      c[2 + d] = b.rho * p.r[d] * w; // r_wf = r_w - r_f = r_ab
      c[2 + Dim + d] = b.v[d] * w;
    }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    const bool wall = phase[a] == std::uint8_t(kernels::Phase::wall);
    T* out = wall ? wall_pressure : interface_pressure;
    if (!wall)
      flags[a] = std::uint8_t((flags[a] & ~kernels::flag::fluid_interface) |
                              (s[0] > T(0) ? kernels::flag::fluid_interface : 0));
    if (!(s[0] > T(0))) { // no fluid neighbour: p_w = 0 (so rho_w = rho0), v_w = v_s
      out[a] = T(-reference.at(position_of(position, a)));
      for (int d = 0; d < Dim; ++d)
        mirror_velocity[d][a] = velocity[d][a];
      return;
    }
    double p = s[1];
    const bool use_a = wall || fluid.interface_acceleration;
    for (int d = 0; d < Dim; ++d)
      p += (double(g[d]) - (use_a ? double(wall_acceleration[d][a]) +
                                        (wall ? 0.0 : double(interface_acceleration[d][a]))
                                  : 0.0)) *
           double(s[2 + d]);
    out[a] = T(p / double(s[0]) - reference.at(position_of(position, a)));
    for (int d = 0; d < Dim; ++d)
      mirror_velocity[d][a] = T(2 * double(velocity[d][a]) - double(s[2 + Dim + d]) / double(s[0]));
  }
};

/// Pressure and Morris viscous acceleration of a fluid particle (walls included as neighbours).
/// A neighbour's velocity in the viscous term is its MirrorVelocity: v_w for a wall, and v
/// itself for a fluid particle (MirrorFluidVelocity keeps it so), which spares the pair loop a
/// phase test.
template <kernels::Real T, int Dim>
struct FluidMomentum {
  static constexpr int terms = Dim;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::gradient;
  // Skipping batches with no neighbour inside pays in 3D (27 stencil cells, most batches
  // empty: 1.25x), not in 2D, where the test is a branch the CPU mispredicts once the fluid has
  // flowed off its lattice: 1.37x slower on a jittered box, 1.28x in example 3.1 at t = 0.25 s
  // (bench_fluid fluid_momentum_pass; docs/kernels.md, "Tuned on a lattice").
  static constexpr bool skip_empty_batches = Dim == 3;
  static constexpr kernels::PairSymmetry symmetry = kernels::PairSymmetry::antisymmetric;
  // Four particles a per batch of b (kernels/pair_once.hpp): 1.12-1.17 times the pass on the
  // jittered box against one a at a time (bench_fluid pair_pass); blocks of 2 gained less
  // (docs/kernels.md, "Blocks of particles a").
  static constexpr std::size_t pair_block = 4;
  FluidFacing<T> facing;
  std::array<const T*, Dim> mirror_velocity;
  std::array<T*, Dim> acceleration;
  T two_mu; ///< mu_a + mu_b for a single fluid [Pa s]
  T eps;    ///< 0.01 h^2 [m^2]

  bool wants(std::size_t a) const {
    return facing.phase[a] == std::uint8_t(kernels::Phase::fluid) ||
           facing.phase[a] == std::uint8_t(kernels::Phase::detached);
  }
  template <class Ld>
  bool wants_any(std::size_t k, const Ld& ld) const {
    return any_fluid_lane(facing.phase, k, ld);
  }
  template <class V>
  using Side = FluidPairSide<V, Dim>;
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    return load_fluid_pair_side<Dim>(facing, mirror_velocity, k, ld);
  }
  template <class Ld>
  Side<typename Ld::value_type> load_own(std::size_t k, const Ld& ld) const {
    auto s = load(k, ld);
    add_own_terms(s);
    return s;
  }
  template <class V>
  std::array<V, terms> pair(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                            const Side<V>& b) const {
    return fluid_pair_term(p, a, b, two_mu, eps);
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    return fluid_pair_acceleration(p, a, b, two_mu, eps);
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    for (int d = 0; d < Dim; ++d)
      acceleration[d][a] += s[d];
  }
};

/// Momentum with the viscous stress form (ViscousForm::stress):
///   dv_a/dt += sum_b m_b [ -(p_a/rho_a^2 + p_b/rho_b^2) grad W + (S_a/rho_a^2 + S_b/rho_b^2) .
///   grad W ]
/// for fluid neighbours, and the pressure plus the Morris term with v_w for wall neighbours.
template <kernels::Real T, int Dim>
struct FluidMomentumStress {
  static constexpr int terms = Dim;
  static constexpr int in_plane = Dim == 3 ? 6 : 3; // S_zz does not enter the 2D momentum
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::gradient;
  static constexpr bool skip_empty_batches = true;
  FluidFacing<T> facing;
  std::array<const T*, Dim> mirror_velocity;
  std::array<const T*, in_plane> stress;
  std::array<T*, Dim> acceleration;
  T two_mu;
  T eps;

  bool wants(std::size_t a) const {
    return facing.phase[a] == std::uint8_t(kernels::Phase::fluid) ||
           facing.phase[a] == std::uint8_t(kernels::Phase::detached);
  }
  template <class V>
  struct Side {
    V m, rho, p, wall;
    std::array<V, Dim> v;
    std::array<V, in_plane> s;
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    Side<V> s;
    const auto f = facing.load(k, ld);
    s.m = f.m;
    s.rho = f.rho;
    s.p = f.p;
    // a solid neighbour is a moving wall too: pressure and Morris, no stress of its own
    const V phase = ld(facing.phase, k);
    s.wall =
        phase_weight(phase, kernels::Phase::wall) + phase_weight(phase, kernels::Phase::biofilm);
    for (int d = 0; d < Dim; ++d)
      s.v[d] = ld(mirror_velocity[d], k);
    for (int c = 0; c < in_plane; ++c)
      s.s[c] = ld(stress[c], k);
    return s;
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V r2e = p.r2 + V(eps);
    const V inv = V(T(1)) / (b.rho * b.rho * r2e);
    const V inv_b2 = r2e * inv; // 1 / rho_b^2
    const V inv_a2 = V(T(1)) / (a.rho * a.rho);
    const V pressure_term = V(T(0)) - b.m * p.f * (a.p * inv_a2 + b.p * inv_b2);
    const V fluid_b = V(T(1)) - b.wall;
    const V wall_viscous = b.wall * b.m * V(two_mu) * p.f * p.r2 * b.rho * inv / a.rho;
    const V stress_scale = fluid_b * b.m * p.f;
    std::array<V, terms> c;
    for (int i = 0; i < Dim; ++i) {
      V t = V(T(0));
      for (int j = 0; j < Dim; ++j) {
        const int k = kernels::field::symmetric_index(i, j, Dim);
        t = t + (a.s[k] * inv_a2 + b.s[k] * inv_b2) * p.r[j];
      }
      c[i] = pressure_term * p.r[i] + stress_scale * t + wall_viscous * (a.v[i] - b.v[i]);
    }
    return c;
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    for (int d = 0; d < Dim; ++d)
      acceleration[d][a] += s[d];
  }
};

/// Velocity gradient (Eq. 7) of the fluid particles for the stress form, seeing wall neighbours
/// at their mirrored velocity v_w (through MirrorVelocity), so the shear at a wall is resolved.
template <kernels::Real T, int Dim>
struct FluidVelocityGradient : kernels::VelocityGradientSum<T, Dim> {
  const std::uint8_t* phase;
  bool wants(std::size_t a) const {
    return phase[a] == std::uint8_t(kernels::Phase::fluid) ||
           phase[a] == std::uint8_t(kernels::Phase::detached);
  }
};

/// S = 2 mu (D - tr(D)/3 I), D = (L + L^T)/2 (Eqs. 19, 20) for fluid particles; 2D keeps S_zz.
template <kernels::Real T, int Dim>
struct NewtonianStress {
  using view_type =
      kernels::View<T, Dim, In<fld::VelocityGradient>, In<fld::PhaseTag>, Out<fld::Stress>>;
  static constexpr const char* name = "newtonian_stress";
  static constexpr Granularity granularity = Granularity::particles;
  FluidParams fluid;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    const T two_mu = T(2 * fluid.dynamic_viscosity);
    for (std::size_t a = first; a < last; ++a) {
      if (phase[a] != std::uint8_t(kernels::Phase::fluid) &&
          phase[a] != std::uint8_t(kernels::Phase::detached))
        continue; // walls carry no stress, and a solid's is its own (solid.hpp)
      auto L = [&](int i, int j) { return v.template get<fld::VelocityGradient>(i * Dim + j)[a]; };
      T trace = 0;
      for (int i = 0; i < Dim; ++i)
        trace += L(i, i);
      for (int i = 0; i < Dim; ++i)
        for (int j = i; j < Dim; ++j) {
          const T d = T(0.5) * (L(i, j) + L(j, i)) - (i == j ? trace / T(3) : T(0));
          v.template get<fld::Stress>(kernels::field::symmetric_index(i, j, Dim))[a] = two_mu * d;
        }
      if constexpr (Dim == 2)
        v.template get<fld::Stress>(3)[a] = two_mu * (-trace / T(3)); // S_zz, plane strain
    }
  }
};

/// Continuity (Eq. 12) for the fluid particles: a wall's density comes from the extrapolation
/// (Eq. 28) and a solid's from the solid's own pass (solid.hpp), so both are skipped as
/// particles; as neighbours they still count.
template <kernels::Real T, int Dim>
struct FluidContinuityRate : kernels::ContinuityRate<T, Dim> {
  // Three particles a per batch of b: 1.12-1.15 times the pass (bench_fluid pair_pass). With
  // four it was slower than with two, 0.80-0.81 against 0.71-0.73 ms (docs/kernels.md,
  // "Blocks of particles a").
  static constexpr std::size_t pair_block = 3;
  FluidFacing<T> facing; ///< a solid neighbour enters with its fluid-side mass m_w
  bool wants(std::size_t a) const {
    return facing.phase[a] == std::uint8_t(kernels::Phase::fluid) ||
           facing.phase[a] == std::uint8_t(kernels::Phase::detached);
  }
  template <class Ld>
  bool wants_any(std::size_t k, const Ld& ld) const {
    return any_fluid_lane(facing.phase, k, ld);
  }
  template <class Ld>
  auto load(std::size_t k, const Ld& ld) const {
    auto s = kernels::ContinuityRate<T, Dim>::load(k, ld);
    s.m = facing.mass_at(k, ld);
    return s;
  }
};

/// MirrorVelocity = v for freely moving particles, so the momentum pass reads one velocity
/// field for every neighbour (walls hold v_w there, from the wall extrapolation).
template <kernels::Real T, int Dim>
struct MirrorFluidVelocity {
  using view_type =
      kernels::View<T, Dim, In<fld::Velocity>, In<fld::PhaseTag>, Out<fld::MirrorVelocity>>;
  static constexpr const char* name = "mirror_fluid_velocity";
  static constexpr Granularity granularity = Granularity::particles;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    const std::uint8_t* phase = v.template get<fld::PhaseTag>();
    for (int d = 0; d < Dim; ++d) {
      const T* u = v.template get<fld::Velocity>(d);
      T* w = v.template get<fld::MirrorVelocity>(d);
      for (std::size_t i = first; i < last; ++i)
        if (phase[i] != std::uint8_t(kernels::Phase::wall))
          w[i] = u[i];
    }
  }
};

// --- Compiled passes and their stages -----------------------------------------------------------

template <kernels::Real T, int Dim>
using WallView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::PhaseTag>, In<fld::Density>,
                  In<fld::Acceleration>, In<fld::InterfaceAcceleration>, Out<fld::Pressure>,
                  Out<fld::InterfacePressure>, Out<fld::MirrorVelocity>, Out<fld::Flags>>;
template <kernels::Real T, int Dim>
using MomentumView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Mass>, In<fld::Density>, In<fld::Pressure>,
                  In<fld::InterfaceDensity>, In<fld::InterfacePressure>, In<fld::MirrorVelocity>,
                  In<fld::PhaseTag>, Out<fld::Acceleration>>;

template <kernels::Real T, int Dim>
using FluidContinuityView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Velocity>, In<fld::Mass>, In<fld::Density>,
                  In<fld::PhaseTag>, Out<fld::DensityRate>>;

template <kernels::Real T, int Dim>
using FluidGradientView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Mass>, In<fld::Density>,
                  In<fld::MirrorVelocity>, In<fld::PhaseTag>, Out<fld::VelocityGradient>>;
template <kernels::Real T, int Dim>
using StressMomentumView =
    kernels::View<T, Dim, In<fld::Position>, In<fld::Mass>, In<fld::Density>, In<fld::Pressure>,
                  In<fld::InterfaceDensity>, In<fld::InterfacePressure>, In<fld::MirrorVelocity>,
                  In<fld::Stress>, In<fld::PhaseTag>, Out<fld::Acceleration>>;

/// L_a (Eq. 7) of the fluid particles of `block`, walls seen at v_w.
template <kernels::Real T, int Dim>
void fluid_velocity_gradient(const kernels::CellList<T, Dim>& cells,
                             const kernels::SmoothingKernel<T, Dim>& kernel,
                             const FluidGradientView<T, Dim>& view, kernels::Backend backend,
                             CellBlock block);
/// Adds the pressure, viscous-stress and wall Morris accelerations to the fluid of `block`.
template <kernels::Real T, int Dim>
void fluid_momentum_stress(const kernels::CellList<T, Dim>& cells,
                           const kernels::SmoothingKernel<T, Dim>& kernel,
                           const StressMomentumView<T, Dim>& view, const FluidParams& fluid,
                           kernels::Backend backend, CellBlock block);

/// drho/dt (Eq. 12) for the non-wall particles of `block`.
template <kernels::Real T, int Dim>
void fluid_continuity(const kernels::CellList<T, Dim>& cells,
                      const kernels::SmoothingKernel<T, Dim>& kernel,
                      const FluidContinuityView<T, Dim>& view, const FluidParams& fluid,
                      kernels::Backend backend, CellBlock block);
/// The same for every particle, each pair evaluated once (kernels/pair_once.hpp).
template <kernels::Real T, int Dim>
void fluid_continuity_each_pair_once(const kernels::CellList<T, Dim>& cells,
                                     const kernels::SmoothingKernel<T, Dim>& kernel,
                                     const FluidContinuityView<T, Dim>& view,
                                     const FluidParams& fluid,
                                     const kernels::PairOnceRunner<T>& runner);

/// Wall pressure and mirrored velocity (Eqs. 25, 28) for the walls of `block`; WallDensity
/// derives rho_w afterwards.
template <kernels::Real T, int Dim>
void wall_extrapolation(const kernels::CellList<T, Dim>& cells,
                        const kernels::SmoothingKernel<T, Dim>& kernel,
                        const WallView<T, Dim>& view, const FluidParams& fluid,
                        const std::type_identity_t<std::array<T, Dim>>& g,
                        const PressureReference<Dim>& reference, kernels::Backend backend,
                        CellBlock block);
/// Adds the pressure and viscous accelerations to the fluid particles of `block`.
template <kernels::Real T, int Dim>
void fluid_momentum(const kernels::CellList<T, Dim>& cells,
                    const kernels::SmoothingKernel<T, Dim>& kernel,
                    const MomentumView<T, Dim>& view, const FluidParams& fluid,
                    kernels::Backend backend, CellBlock block);
/// The same for every particle, each pair evaluated once (kernels/pair_once.hpp).
template <kernels::Real T, int Dim>
void fluid_momentum_each_pair_once(const kernels::CellList<T, Dim>& cells,
                                   const kernels::SmoothingKernel<T, Dim>& kernel,
                                   const MomentumView<T, Dim>& view, const FluidParams& fluid,
                                   const kernels::PairOnceRunner<T>& runner);

template <kernels::Real T, int Dim>
struct FluidVelocityGradientStage {
  using view_type = FluidGradientView<T, Dim>;
  static constexpr const char* name = "fluid_velocity_gradient";
  kernels::SmoothingKernel<T, Dim> kernel;
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    fluid_velocity_gradient(cells, kernel, v, backend, block);
  }
};

template <kernels::Real T, int Dim>
struct FluidMomentumStressStage {
  using view_type = StressMomentumView<T, Dim>;
  static constexpr const char* name = "fluid_momentum";
  kernels::SmoothingKernel<T, Dim> kernel;
  FluidParams fluid;
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    fluid_momentum_stress(cells, kernel, v, fluid, backend, block);
  }
};

// The continuity and momentum stages run over all particles at once (Granularity::whole):
// with the SIMD backend each pair is evaluated once, in the runner's fixed chunks, which its
// ParallelFor may run on several threads (kernels/pair_once.hpp); with the scalar backend they
// run the scalar gather, the reference, in the calling thread. A host that calls them for a
// part of the cells gets the gather over that part (each pair once writes neighbours).

/// Whether `block` is every cell of `cells`.
template <class Cells>
bool covers_all(const Cells& cells, CellBlock block) {
  return block.begin == 0 && block.end == cells.cell_count();
}

template <kernels::Real T, int Dim>
struct FluidContinuityStage {
  using view_type = FluidContinuityView<T, Dim>;
  static constexpr const char* name = "continuity";
  static constexpr Granularity granularity = Granularity::whole;
  kernels::SmoothingKernel<T, Dim> kernel;
  FluidParams fluid;
  kernels::Backend backend = kernels::Backend::simd;
  kernels::PairOnceRunner<T> runner{};
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    if (backend == kernels::Backend::simd && covers_all(cells, block))
      fluid_continuity_each_pair_once(cells, kernel, v, fluid, runner);
    else
      fluid_continuity(cells, kernel, v, fluid, backend, block);
  }
};

template <kernels::Real T, int Dim>
struct WallExtrapolationStage {
  using view_type = WallView<T, Dim>;
  static constexpr const char* name = "wall_extrapolation";
  kernels::SmoothingKernel<T, Dim> kernel;
  FluidParams fluid;
  BodyForce<T, Dim> body_force; ///< the run's: Eq. 28's g(t), and the split's p_h
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    const double t = info.time + info.dt;
    wall_extrapolation(cells, kernel, v, fluid, body_force.at(info), body_force.reference(t),
                       backend, block);
  }
};

template <kernels::Real T, int Dim>
struct FluidMomentumStage {
  using view_type = MomentumView<T, Dim>;
  static constexpr const char* name = "fluid_momentum";
  static constexpr Granularity granularity = Granularity::whole;
  kernels::SmoothingKernel<T, Dim> kernel;
  FluidParams fluid;
  kernels::Backend backend = kernels::Backend::simd;
  kernels::PairOnceRunner<T> runner{};
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    if (backend == kernels::Backend::simd && covers_all(cells, block))
      fluid_momentum_each_pair_once(cells, kernel, v, fluid, runner);
    else
      fluid_momentum(cells, kernel, v, fluid, backend, block);
  }
};

} // namespace biosph::physics
