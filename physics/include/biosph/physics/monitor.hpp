#pragma once
// What a run reports of its particles, outside the step: the motion part of the monitor CSV
// (kinetic energy, largest speed, particle count) and probes, SPH interpolation at fixed
// points. Both walk all particles once per sample, which the run takes rarely.

#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"
#include "biosph/physics/discretisation.hpp"
#include "biosph/physics/hydrostatic_field.hpp"
#include "biosph/physics/module.hpp"

#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace biosph::physics {

/// The kinetic energy and largest speed of everything that moves freely (walls left out), and
/// the particle count.
template <kernels::Real T, int Dim>
class MotionMonitor final : public MonitorPart<T, Dim> {
 public:
  std::vector<std::string> columns() const override {
    return {std::string("kinetic_energy [J") + (Dim == 2 ? "/m]" : "]"), "max_speed [m/s]",
            "particles"};
  }
  void sample(const kernels::ParticleBuffer<T, Dim>& buf, double,
              std::vector<double>& row) override {
    namespace f = kernels::field;
    const auto phase = buf.template span<f::PhaseTag>();
    const auto m = buf.template span<f::Mass>();
    double ke = 0, vmax = 0;
    for (std::size_t i = 0; i < buf.size(); ++i) {
      if (phase[i] == std::uint8_t(kernels::Phase::wall))
        continue;
      double v2 = 0;
      for (int d = 0; d < Dim; ++d)
        v2 += double(buf.template span<f::Velocity>(d)[i]) *
              double(buf.template span<f::Velocity>(d)[i]);
      ke += 0.5 * double(m[i]) * v2;
      vmax = std::max(vmax, std::sqrt(v2));
    }
    row.insert(row.end(), {ke, vmax, double(buf.size())});
  }
};

/// What a probe interpolates.
enum class ProbeField { velocity, pressure, density };

/// Shepard-normalised SPH interpolation at a point x (MODEL.md sec. 3, Eq. 2, normalised so
/// that a constant is reproduced next to walls and free surfaces):
///   f(x) = sum_b V_b f_b W(x - x_b) / sum_b V_b W(x - x_b)
/// over the fluid and biofilm particles b within the support (walls left out), with minimum
/// images on periodic axes. Brute force: probes are few and sampled rarely. Returns the
/// normalising sum first, then the fields in order (velocity: Dim values); where the sum is 0 (no
/// particle within 2h) the values are NaN. The pressure is the stored one plus what the
/// hydrostatic split took off (`reference`).
template <kernels::Real T, int Dim>
std::vector<double> probe(const kernels::ParticleBuffer<T, Dim>& buf,
                          const kernels::SmoothingKernel<T, Dim>& w, const Domain& domain,
                          const std::array<double, 3>& x, const std::vector<ProbeField>& fields,
                          const PressureReference<Dim>& reference) {
  namespace f = kernels::field;
  std::vector<double> sums(1, 0.0);
  for (const auto q : fields)
    sums.resize(sums.size() + (q == ProbeField::velocity ? Dim : 1), 0.0);
  const auto phase = buf.template span<f::PhaseTag>();
  const auto m = buf.template span<f::Mass>();
  const auto rho = buf.template span<f::Density>();
  const double support2 = double(w.support()) * double(w.support());
  for (std::size_t b = 0; b < buf.size(); ++b) {
    if (phase[b] == std::uint8_t(kernels::Phase::wall))
      continue;
    double r2 = 0;
    std::array<double, Dim> xb;
    for (int a = 0; a < Dim; ++a) {
      xb[a] = double(buf.template span<f::Position>(a)[b]);
      double d = x[std::size_t(a)] - xb[a];
      if (domain.periodic[std::size_t(a)])
        d -= domain.length(a) * std::round(d / domain.length(a));
      r2 += d * d;
    }
    if (r2 >= support2)
      continue;
    const double vw = double(m[b]) / double(rho[b]) * double(w(T(r2)).w);
    sums[0] += vw;
    std::size_t k = 1;
    for (const auto q : fields) {
      if (q == ProbeField::velocity)
        for (int d = 0; d < Dim; ++d)
          sums[k++] += vw * double(buf.template span<f::Velocity>(d)[b]);
      else if (q == ProbeField::pressure)
        sums[k++] += vw * (double(buf.template span<f::Pressure>()[b]) + reference.at(xb));
      else
        sums[k++] += vw * double(rho[b]);
    }
  }
  for (std::size_t k = 1; k < sums.size(); ++k)
    sums[k] = sums[0] > 0 ? sums[k] / sums[0] : std::numeric_limits<double>::quiet_NaN();
  return sums;
}

} // namespace biosph::physics
