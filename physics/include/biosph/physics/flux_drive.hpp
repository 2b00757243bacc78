#pragma once
// A flux drive for a channel periodic along one axis (docs/fsi.md, "The channel's flux").
//
// A periodic cell forces the pressure to be periodic too, so nothing balances the pressure
// drop across a body in the channel: the flow through the cell slows until the walls' drag
// alone carries it. In a long channel with one body the far flow keeps its flux, and the drop
// is spread over a length that makes its gradient vanish. The drive restores that: a uniform
// acceleration a(t) along the axis, the mean pressure gradient the periodic cell cannot have,
// set between steps so that the fluid's volume flux through a cross-section
//   Q = sum_f m_f u_f / (rho0 L)          (L the cell's length along the axis)
// holds a target Q*. With the mean-velocity error e = (Q* - Q) rho0 L / M_f (M_f the fluid's
// mass) and the fluid's mean acceleration <a> of the last step, which the previous drive a_p
// took part in, the next drive is
//   a = e / tau - (<a> - a_p)
// It cancels what every other force does to the fluid's mean momentum (the plate's drag, the
// walls', the body in the way; one step late) and relaxes the flux to Q* over tau:
// d<u>/dt = e / tau. In the steady state a is the mean pressure gradient over rho0. There is
// no integral to wind up while the flow starts, and a drag that grows as the body bends is
// followed at once, not with a lag.
// Fluid and detached particles are the fluid here; BodyForce applies a to them, and
// rho_f / rho_s of it to solids (the gradient pushes on their volume).

#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/particle_buffer.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace biosph::physics {

struct FluxDriveParams {
  int axis = 0;          ///< the periodic axis it drives along
  double flux = 0;       ///< Q* [m^2/s in 2D (per unit depth), m^3/s in 3D]
  double relaxation = 0; ///< tau [s]
  double length = 0;     ///< L, the periodic cell's length along the axis [m]
  double rho0 = 0;       ///< the fluid's rest density [kg/m^3]

  void validate(int dim) const {
    auto bad = [](const std::string& what) { throw std::invalid_argument("flux drive: " + what); };
    if (axis < 0 || axis >= dim)
      bad("axis " + std::to_string(axis) + " outside a " + std::to_string(dim) + "D domain");
    if (!std::isfinite(flux))
      bad("the target flux must be finite");
    if (!(relaxation > 0) || !std::isfinite(relaxation))
      bad("the relaxation time must be > 0 s");
    if (!(length > 0) || !(rho0 > 0))
      bad("the cell length and the rest density must be > 0");
  }
};

class FluxDrive {
 public:
  /// `applied`: the drive of the step that made the buffer's accelerations (0 when the
  /// accelerations were made without one; a checkpoint keeps it).
  explicit FluxDrive(const FluxDriveParams& p, double applied = 0)
      : p_(p)
      , applied_(applied) {}

  /// The fluid's volume flux along the axis now, Q = sum m u / (rho0 L).
  template <kernels::Real T, int Dim>
  double flux(const kernels::ParticleBuffer<T, Dim>& buf) const {
    return fluid_sums(buf).momentum / (p_.rho0 * p_.length);
  }

  /// The drive for the next step, from the state in buf (velocities and the accelerations of
  /// the last step), as a vector along the axis.
  template <kernels::Real T, int Dim>
  std::array<double, 3> update(const kernels::ParticleBuffer<T, Dim>& buf) {
    const auto s = fluid_sums(buf);
    std::array<double, 3> a{};
    if (!(s.mass > 0))
      return a; // no fluid left to drive
    const double error = (p_.flux * p_.rho0 * p_.length - s.momentum) / s.mass; // [m/s]
    const double others = s.force / s.mass - applied_; // what the rest does to <u>
    applied_ = error / p_.relaxation - others;
    a[std::size_t(p_.axis)] = applied_;
    return a;
  }

  /// The drive last returned [m/s^2]: the controller's state, which a checkpoint keeps.
  double applied() const { return applied_; }
  const FluxDriveParams& params() const { return p_; }

 private:
  struct Sums {
    double momentum = 0, force = 0, mass = 0; ///< sum m u, sum m a along the axis, sum m
  };
  /// The sums in `lanes` interleaved partial sums (particle i adds to lane i % lanes), added
  /// in lane order at the end: the same bits on any machine and thread count, and a loop the
  /// compiler vectorises. One running sum was a chain of dependent adds, 3 % of the example
  /// 3.1 step, in which the other thread waits (docs/fsi.md, "Throughput"). Not inlined: the
  /// compiler may fuse m u + s into one multiply-add in one caller and not in another, and the
  /// sum cancels to a small flux, so the drive and the monitor would read different last bits.
  template <kernels::Real T, int Dim>
  [[gnu::noinline]] Sums fluid_sums(const kernels::ParticleBuffer<T, Dim>& buf) const {
    namespace fld = physics::field;
    constexpr std::size_t lanes = 8;
    const auto phase = buf.template span<fld::PhaseTag>();
    const auto m = buf.template span<fld::Mass>();
    const auto u = buf.template span<fld::Velocity>(p_.axis);
    const auto acc = buf.template span<fld::Acceleration>(p_.axis);
    std::array<double, lanes> momentum{}, force{}, mass{};
    auto add = [&](std::size_t lane, std::size_t i) {
      const bool fluid = phase[i] == std::uint8_t(kernels::Phase::fluid) ||
                         phase[i] == std::uint8_t(kernels::Phase::detached);
      const double mi = fluid ? double(m[i]) : 0.0;
      momentum[lane] += mi * double(u[i]);
      force[lane] += mi * double(acc[i]);
      mass[lane] += mi;
    };
    const std::size_t n = buf.size(), full = n / lanes * lanes;
    for (std::size_t i = 0; i < full; i += lanes)
      for (std::size_t k = 0; k < lanes; ++k)
        add(k, i + k);
    for (std::size_t i = full; i < n; ++i)
      add(i - full, i);
    Sums s;
    for (std::size_t k = 0; k < lanes; ++k) {
      s.momentum += momentum[k];
      s.force += force[k];
      s.mass += mass[k];
    }
    return s;
  }

  FluxDriveParams p_;
  double applied_ = 0;
};

} // namespace biosph::physics
