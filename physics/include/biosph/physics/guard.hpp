#pragma once
// Stops a run that went wrong, instead of producing garbage: a non-finite position, velocity
// or density, or a particle outside the domain on an axis without periodicity (it left through
// a wall). The error names the particle's id, its position and the step.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/physics/stage.hpp"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace biosph::physics {

/// The guard's complaint.
class RunAborted : public std::runtime_error {
  using std::runtime_error::runtime_error;
};

template <kernels::Real T, int Dim>
struct Guard {
  using view_type =
      kernels::View<T, Dim, kernels::In<kernels::field::Position>,
                    kernels::In<kernels::field::Velocity>, kernels::In<kernels::field::Density>,
                    kernels::In<kernels::field::Id>>;
  static constexpr const char* name = "guard";
  kernels::GridSpec<T, Dim> domain; ///< particles must stay inside on non-periodic axes
  T margin = 0;                     ///< tolerance beyond the box [m]

  // One pass over all particles, in two sweeps: a bad position or velocity is the cause, a bad
  // density the consequence one step later (continuity spreads it to the neighbours), so the
  // first sweep names the particle that went wrong.
  static constexpr Granularity granularity = Granularity::whole;

  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block,
                  const StepInfo& info) const {
    namespace f = physics::field;
    const auto [first, last] = particle_range(cells, block);
    if (all_sound(v, first, last))
      return; // the sweeps below only to name the culprit
    for (std::size_t i = first; i < last; ++i)
      for (int a = 0; a < Dim; ++a) {
        const T x = v.template get<f::Position>(a)[i];
        if (!std::isfinite(x) || !std::isfinite(v.template get<f::Velocity>(a)[i]))
          fail(v, i, "has a non-finite position or velocity", info);
        if (!domain.periodic[a] && (x < domain.lower[a] - margin || x > domain.upper[a] + margin))
          fail(v, i, "left the domain", info);
      }
    for (std::size_t i = first; i < last; ++i)
      if (!std::isfinite(v.template get<f::Density>()[i]))
        fail(v, i, "has a non-finite density", info);
  }

 private:
  // Whether every particle of [first, last) passes, as a loop without early exit that the
  // compiler vectorises: x - x == 0 holds for finite x only, and a comparison with NaN is false.
  // The sweeps that name a particle took 2 % of the example 3.1 step, one thread alone.
  bool all_sound(const view_type& v, std::size_t first, std::size_t last) const {
    namespace f = physics::field;
    bool bad = false;
    for (int a = 0; a < Dim; ++a) {
      const T* x = v.template get<f::Position>(a);
      const T* u = v.template get<f::Velocity>(a);
      const bool bounded = !domain.periodic[a];
      const T lo = domain.lower[a] - margin, hi = domain.upper[a] + margin;
      const T lower = bounded ? lo : -std::numeric_limits<T>::infinity();
      const T upper = bounded ? hi : std::numeric_limits<T>::infinity();
      int fault = 0; // | and & rather than || and &&: no branch in the loop
      for (std::size_t i = first; i < last; ++i)
        fault |=
            !((x[i] - x[i] == T(0)) & (u[i] - u[i] == T(0)) & (x[i] >= lower) & (x[i] <= upper));
      bad |= fault != 0;
    }
    const T* rho = v.template get<f::Density>();
    int fault = 0;
    for (std::size_t i = first; i < last; ++i)
      fault |= !(rho[i] - rho[i] == T(0));
    return !bad && fault == 0;
  }
  [[noreturn]] static void fail(const view_type& v, std::size_t i, const char* what,
                                const StepInfo& info) {
    namespace f = physics::field;
    std::ostringstream msg;
    msg << "particle " << v.template get<f::Id>()[i] << " " << what << " at step " << info.step
        << " (t = " << info.time << " s), position (";
    for (int a = 0; a < Dim; ++a)
      msg << (a ? ", " : "") << v.template get<f::Position>(a)[i];
    msg << ")";
    throw RunAborted(msg.str());
  }
};

} // namespace biosph::physics
