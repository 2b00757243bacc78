#pragma once
// Time-step rules (MODEL.md sec. 10, the paper's Eqs. 40 and 41):
//   dt = safety * min( 0.25 h / (c_max + |v|_max),   acoustic (Eq. 40)
//                      0.125 h^2 / nu,               viscous  (Eq. 40)
//                      0.25 sqrt(h / |a|_max),       force    (Eq. 40)
//                      0.125 h^2 / D )               diffusion (Eq. 41)
// A term whose physics is absent (nu = 0, D = 0, a = 0, no sound speed and no motion) drops out.

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace biosph::physics {

struct TimeStepRule {
  double h = 0;                   ///< smoothing length [m]
  double sound_speed = 0;         ///< largest sound speed c_max (fluid c0, solid P-wave) [m/s]
  double kinematic_viscosity = 0; ///< largest nu [m^2/s]
  double diffusivity = 0;         ///< nutrient diffusivity D [m^2/s] (Eq. 41)
  double safety = 1.0;            ///< factor in (0, 1] applied to the minimum
  double fixed_dt = 0;            ///< > 0: use this dt instead of the rule

  void validate() const {
    auto bad = [](const char* what, double v) {
      throw std::invalid_argument(std::string("time-step rule: ") + what + " is " +
                                  std::to_string(v));
    };
    if (!(h > 0) || !std::isfinite(h))
      bad("smoothing length h (must be > 0)", h);
    if (!(sound_speed >= 0))
      bad("sound speed (must be >= 0)", sound_speed);
    if (!(kinematic_viscosity >= 0))
      bad("kinematic viscosity (must be >= 0)", kinematic_viscosity);
    if (!(diffusivity >= 0))
      bad("diffusivity (must be >= 0)", diffusivity);
    if (!(safety > 0 && safety <= 1))
      bad("safety factor (must be in (0, 1])", safety);
    if (!(fixed_dt >= 0) || !std::isfinite(fixed_dt))
      bad("fixed dt (must be >= 0)", fixed_dt);
  }
};

/// The step size for the largest speed v_max and acceleration a_max now.
inline double stable_time_step(const TimeStepRule& rule, double v_max, double a_max) {
  rule.validate();
  if (rule.fixed_dt > 0)
    return rule.fixed_dt;
  if (!std::isfinite(v_max) || !std::isfinite(a_max))
    throw std::domain_error("time step: non-finite largest speed or acceleration (" +
                            std::to_string(v_max) + ", " + std::to_string(a_max) + ")");
  double dt = std::numeric_limits<double>::infinity();
  const double h = rule.h;
  if (rule.sound_speed + v_max > 0)
    dt = std::min(dt, 0.25 * h / (rule.sound_speed + v_max));
  if (rule.kinematic_viscosity > 0)
    dt = std::min(dt, 0.125 * h * h / rule.kinematic_viscosity);
  if (a_max > 0)
    dt = std::min(dt, 0.25 * std::sqrt(h / a_max));
  if (rule.diffusivity > 0)
    dt = std::min(dt, 0.125 * h * h / rule.diffusivity);
  if (!std::isfinite(dt))
    throw std::invalid_argument("time step: nothing limits dt (no sound speed, viscosity, "
                                "diffusivity, motion or force); set fixed_dt");
  return rule.safety * dt;
}

} // namespace biosph::physics
