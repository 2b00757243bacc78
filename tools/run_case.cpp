// The case runner: particles from the case's geometry, the fluid model on the velocity-Verlet
// integrator, snapshots and a monitor CSV at the case's intervals, a progress line.

#include "run_case.hpp"

#include "biosph/graph/coupled_model.hpp"
#include "biosph/io/checkpoint.hpp"
#include "biosph/io/snapshot.hpp"
#include "biosph/physics/flux_drive.hpp"
#include "biosph/physics/geometry.hpp"
#include "biosph/physics/hydrostatic.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <sstream>
#include <type_traits>

namespace biosph::tools {

namespace {

namespace fld = kernels::field;

template <class T, int Dim>
struct Setup {
  graph::FluidModel<T, Dim> model;     ///< the fluid (a fluid-only case)
  graph::SolidModel<T, Dim> solid;     ///< the biofilm solid (a solid-only case)
  graph::CoupledModel<T, Dim> coupled; ///< both, through the interface (fluid and biofilm)
  bool has_fluid = false, has_solid = false;
  kernels::GridSpec<T, Dim> grid;
  physics::ParticleSet<T, Dim> set;
  std::map<std::string, std::pair<std::size_t, std::size_t>> ids; ///< named geometry -> ids

  bool is_coupled() const { return has_fluid && has_solid; }
  typename graph::VelocityVerlet<T, Dim>::Settings integrator_settings() const {
    return is_coupled() ? coupled.integrator_settings()
           : has_solid  ? solid.integrator_settings()
                        : model.integrator_settings();
  }
  void install(graph::VelocityVerlet<T, Dim>& vv) const {
    if (is_coupled())
      coupled.install(vv, grid);
    else if (has_solid)
      solid.install(vv, grid);
    else
      model.install(vv, grid);
  }
  bool sub_cycles() const { return is_coupled() && coupled.sub_cycle_solid; }
  /// The step of the run (the fluid's when the solid is sub-cycled).
  physics::TimeStepRule time_step_rule(double safety) const {
    return sub_cycles()   ? coupled.fluid_time_step_rule(safety)
           : is_coupled() ? coupled.time_step_rule(safety)
           : has_solid    ? solid.time_step_rule(safety)
                          : model.time_step_rule(safety);
  }
  /// The solid's own step, for its substeps.
  physics::TimeStepRule solid_time_step_rule(double safety) const {
    return coupled.solid_time_step_rule(safety);
  }
};

/// Whether x lies inside a biofilm geometry item (a fluid item does not fill it).
template <class T, int Dim>
bool inside(const io::GeometryItem& g, const std::array<T, Dim>& x) {
  if (g.type == "box") {
    for (int a = 0; a < Dim; ++a)
      if (x[a] < T(g.lower[a]) || x[a] > T(g.upper[a]))
        return false;
    return true;
  }
  if (double(x[g.axis]) < g.centre[g.axis])
    return false;
  double r = 0;
  for (int a = 0; a < Dim; ++a) {
    const double q = (double(x[a]) - g.centre[a]) / g.semi_axes[a];
    r += q * q;
  }
  return r <= 1.0;
}

template <int Dim>
physics::Sides<Dim> sides_of(const io::GeometryItem& g) {
  physics::Sides<Dim> s;
  for (const auto& side : g.sides) {
    const int axis = side[0] - 'x';
    (side[1] == '-' ? s.lower : s.upper)[axis] = true;
  }
  return s;
}

template <class T, int Dim>
Setup<T, Dim> make_setup(const io::Case& c) {
  Setup<T, Dim> s;
  auto& m = s.model;
  m.fluid.rho0 = c.fluid_density;
  m.fluid.dynamic_viscosity = c.fluid_viscosity;
  m.fluid.viscous_form =
      c.viscous_form == "stress" ? physics::ViscousForm::stress : physics::ViscousForm::morris;
  double g2 = 0;
  for (int a = 0; a < Dim; ++a)
    g2 += c.gravity[a] * c.gravity[a];
  m.fluid.sound_speed = c.sound_speed > 0
                            ? c.sound_speed
                            : physics::sound_speed_for(c.max_speed, std::sqrt(g2), c.depth);
  m.dx = T(c.dx);
  m.h_over_dx = T(c.h_over_dx);
  m.kernel_shape = c.kernel == "wendland_c2" ? kernels::KernelShape::wendland_c2
                                             : kernels::KernelShape::cubic_spline;
  for (int a = 0; a < Dim; ++a)
    m.g[a] = T(c.gravity[a] + c.body_force[a]);
  m.g_ramp = c.ramp_time;
  m.damping = c.damping;
  if (c.has_fluid && c.has_solid) // a flux drive's pressure gradient pushes on the solid's volume
    m.solid_drive_scale = c.fluid_density / c.solid_density;
  m.skin = T(c.skin * c.dx);
  s.has_fluid = c.has_fluid;
  s.has_solid = c.has_solid;
  auto& sm = s.solid;
  sm.solid.rho0 = c.solid_density;
  sm.solid.youngs_modulus = c.youngs_modulus;
  sm.solid.poisson_ratio = c.poisson_ratio;
  sm.solid.max_poisson_ratio = c.max_poisson_ratio;
  sm.solid.plane = c.plane == "plane_stress" ? physics::PlaneModel::plane_stress
                                             : physics::PlaneModel::plane_strain;
  sm.solid.alpha = c.av_alpha;
  sm.solid.beta = c.av_beta;
  sm.solid.artificial_stress = c.artificial_stress;
  sm.solid.stress_epsilon = c.stress_epsilon;
  sm.solid.stress_exponent = c.stress_exponent;
  sm.solid.correct_gradient = c.correct_gradient;
  sm.solid.correct_at_interface = c.interface_divergence == "corrected";
  sm.solid.formulation = c.formulation == "total_lagrangian"
                             ? physics::SolidFormulation::total_lagrangian
                             : physics::SolidFormulation::updated_lagrangian;
  sm.solid.hourglass = c.hourglass;
  sm.solid.h_over_dx = c.solid_h_over_dx;
  // one discretisation for both models
  static_cast<graph::Discretisation<T, Dim>&>(sm) =
      static_cast<const graph::Discretisation<T, Dim>&>(m);
  sm.wall_rest_density = c.fluid_density; // walls are made with the fluid's density
  for (int a = 0; a < Dim; ++a) {
    s.grid.lower[a] = T(c.domain_lower[a]);
    s.grid.upper[a] = T(c.domain_upper[a]);
    s.grid.periodic[a] = c.periodic[a];
  }
  s.grid.cutoff = m.cutoff();
  auto& cm = s.coupled;
  static_cast<graph::Discretisation<T, Dim>&>(cm) =
      static_cast<const graph::Discretisation<T, Dim>&>(m);
  cm.fluid = m.fluid;
  cm.fluid.interface_acceleration = c.interface_acceleration;
  cm.solid = sm.solid;
  cm.viscous_coupling = c.viscous_coupling;
  cm.sub_cycle_solid = c.sub_cycle_solid;
  std::vector<const io::GeometryItem*> solids_so_far;
  for (const auto& g : c.geometry) {
    std::array<T, Dim> lo, hi, v;
    for (int a = 0; a < Dim; ++a) {
      lo[a] = T(g.lower[a]);
      hi[a] = T(g.upper[a]);
      v[a] = T(g.velocity[a]);
    }
    const std::size_t first = s.set.size(); // ids are insertion order (ParticleSet::write)
    const bool solid = g.phase == "biofilm";
    const auto phase = solid ? kernels::Phase::biofilm : kernels::Phase::fluid;
    const T rho = T(solid ? c.solid_density : c.fluid_density);
    const std::uint8_t flags = g.anchored ? kernels::flag::prescribed : 0;
    if (g.type == "box") {
      s.set.add_box(lo, hi, T(c.dx), phase, rho, v, flags);
    } else if (g.type == "half_ellipsoid") {
      std::array<T, Dim> centre, semi;
      for (int a = 0; a < Dim; ++a) {
        centre[a] = T(g.centre[a]);
        semi[a] = T(g.semi_axes[a]);
      }
      s.set.add_half_ellipsoid(centre, semi, g.axis, T(c.dx), phase, rho, v, flags);
    } else
      s.set.add_walls(lo, hi, T(c.dx), g.layers, sides_of<Dim>(g), T(c.fluid_density), v);
    if (solid) {
      // an earlier fluid or wall entry would put particles inside this body
      if (std::size_t hits = s.set.count_if(
              [&](const std::array<T, Dim>& x) { return inside<T, Dim>(g, x); }, 0, first);
          hits > 0)
        throw io::CaseError("geometry[" + std::to_string(&g - c.geometry.data()) + "] (biofilm" +
                            (g.name.empty() ? "" : " \"" + g.name + "\"") + ") overlaps " +
                            std::to_string(hits) +
                            " particles of an earlier entry: list biofilm bodies before the "
                            "fluid and walls around them (docs/case-file.md)");
      solids_so_far.push_back(&g);
    } else // fluid and walls fill their region except where an earlier biofilm body lies
      s.set.remove_if(
          [&](const std::array<T, Dim>& x) {
            return std::any_of(solids_so_far.begin(), solids_so_far.end(),
                               [&](const io::GeometryItem* b) { return inside<T, Dim>(*b, x); });
          },
          first);
    if (!g.name.empty())
      s.ids[g.name] = {first, s.set.size()};
  }
  return s;
}

/// The biofilm's tip: of the biofilm particles that start highest (along -g, or +y without
/// gravity), the one nearest their mean position across. Its displacement goes into the
/// monitor (the paper's example 3.1 follows the block's tip).
template <int Dim>
struct Tip {
  std::uint64_t id = 0;
  std::array<double, Dim> start{};
};
template <class T, int Dim>
std::optional<Tip<Dim>> find_tip(const kernels::ParticleBuffer<T, Dim>& buf, const io::Case& c) {
  std::array<double, Dim> up{};
  double g2 = 0;
  for (int a = 0; a < Dim; ++a)
    g2 += c.gravity[a] * c.gravity[a];
  for (int a = 0; a < Dim; ++a)
    up[a] = g2 > 0 ? -c.gravity[a] / std::sqrt(g2) : (a == 1 ? 1.0 : 0.0);
  const auto phase = buf.template span<fld::PhaseTag>();
  auto x = [&](std::size_t i, int a) { return double(buf.template span<fld::Position>(a)[i]); };
  auto height = [&](std::size_t i) {
    double h = 0;
    for (int a = 0; a < Dim; ++a)
      h += up[a] * x(i, a);
    return h;
  };
  double top = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (phase[i] == std::uint8_t(kernels::Phase::biofilm))
      top = std::max(top, height(i));
  if (!std::isfinite(top))
    return std::nullopt;
  auto in_top_row = [&](std::size_t i) {
    return phase[i] == std::uint8_t(kernels::Phase::biofilm) && height(i) > top - 0.25 * c.dx;
  };
  std::array<double, Dim> mean{};
  double count = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (in_top_row(i)) {
      for (int a = 0; a < Dim; ++a)
        mean[a] += x(i, a);
      count += 1;
    }
  double best = std::numeric_limits<double>::infinity();
  Tip<Dim> tip;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    if (!in_top_row(i))
      continue;
    double d2 = 0;
    for (int a = 0; a < Dim; ++a)
      d2 += std::pow(x(i, a) - mean[a] / count, 2);
    if (d2 < best) {
      best = d2;
      tip.id = buf.template span<fld::Id>()[i];
      for (int a = 0; a < Dim; ++a)
        tip.start[a] = x(i, a);
    }
  }
  return tip;
}

/// Fluid density and solid reference pressure of the hydrostatic start the case asks for;
/// returns the hydrostatic field (none without gravity or fluid).
template <class T, int Dim>
std::optional<physics::HydrostaticField<Dim>>
set_hydrostatic_start(kernels::ParticleBuffer<T, Dim>& buf, const io::Case& c,
                      const physics::FluidParams& fluid) {
  physics::HydrostaticStart<Dim> start;
  for (int a = 0; a < Dim; ++a)
    start.gravity[a] = c.gravity[a];
  start.dx = c.dx;
  start.fluid_density = c.initial_pressure == "hydrostatic";
  start.reference_pressure = c.reference_pressure == "hydrostatic";
  return physics::hydrostatic_start(buf, fluid, start);
}

/// The pressure of particle i as the user reads it: the stored one plus what the hydrostatic
/// split took off (physics/hydrostatic_field.hpp).
template <class T, int Dim>
double pressure_of(const kernels::ParticleBuffer<T, Dim>& buf, std::size_t i,
                   const physics::PressureReference<Dim>& reference) {
  std::array<double, Dim> x;
  for (int a = 0; a < Dim; ++a)
    x[a] = double(buf.template span<fld::Position>(a)[i]);
  return double(buf.template span<fld::Pressure>()[i]) + reference.at(x);
}

template <class T, int Dim>
std::vector<io::SnapshotField> snapshot_fields(const kernels::ParticleBuffer<T, Dim>& buf,
                                               const std::vector<std::string>& names,
                                               const physics::PressureReference<Dim>& reference) {
  const std::size_t n = buf.size();
  std::vector<io::SnapshotField> out;
  auto vector_field = [&](auto tag, const char* name, const char* units) {
    io::SnapshotField f{name, units, 3, std::vector<double>(3 * n, 0.0), {}, {}, "Vector"};
    for (int d = 0; d < Dim; ++d) {
      const auto s = buf.template span<decltype(tag)>(d);
      for (std::size_t i = 0; i < n; ++i)
        f.data[3 * i + d] = double(s[i]);
    }
    out.push_back(std::move(f));
  };
  auto scalar_field = [&](auto tag, const char* name, const char* units) {
    io::SnapshotField f{name, units, 1, std::vector<double>(n), {}, {}, "Scalar"};
    const auto s = buf.template span<decltype(tag)>();
    for (std::size_t i = 0; i < n; ++i)
      f.data[i] = double(s[i]);
    out.push_back(std::move(f));
  };
  vector_field(fld::Position{}, "position", "m");
  for (const auto& name : names) {
    if (name == "position")
      continue;
    if (name == "velocity")
      vector_field(fld::Velocity{}, "velocity", "m/s");
    else if (name == "acceleration")
      vector_field(fld::Acceleration{}, "acceleration", "m/s^2");
    else if (name == "mass")
      scalar_field(fld::Mass{}, "mass", Dim == 2 ? "kg/m" : "kg");
    else if (name == "density")
      scalar_field(fld::Density{}, "density", "kg/m^3");
    else if (name == "pressure") {
      io::SnapshotField f{"pressure", "Pa", 1, std::vector<double>(n), {}, {}, "Scalar"};
      for (std::size_t i = 0; i < n; ++i)
        f.data[i] = pressure_of(buf, i, reference);
      out.push_back(std::move(f));
    } else if (name == "phase") {
      io::SnapshotField f{"phase", "0 fluid, 1 biofilm, 2 wall, 3 detached", 1, {}, {}, {},
                          "Scalar"};
      const auto s = buf.template span<fld::PhaseTag>();
      f.bytes.assign(s.begin(), s.end());
      out.push_back(std::move(f));
    } else if (name == "id") {
      io::SnapshotField f{"id", "1", 1, {}, {}, {}, "Scalar"};
      const auto s = buf.template span<fld::Id>();
      f.integers.assign(s.begin(), s.end());
      out.push_back(std::move(f));
    } else if (name == "deviatoric_stress") {
      const int comps = fld::Stress::components(Dim);
      io::SnapshotField f{"deviatoric_stress",
                          "Pa",
                          comps,
                          std::vector<double>(std::size_t(comps) * n),
                          {},
                          {},
                          "Matrix"};
      for (int c = 0; c < comps; ++c) {
        const auto s = buf.template span<fld::Stress>(c);
        for (std::size_t i = 0; i < n; ++i)
          f.data[std::size_t(comps) * i + c] = double(s[i]);
      }
      out.push_back(std::move(f));
    }
  }
  return out;
}

/// d, a difference of coordinates along axis a, folded to its nearest periodic image (unchanged on
/// an axis that is not periodic).
template <class T, int Dim>
double nearest_image(const kernels::GridSpec<T, Dim>& grid, int a, double d) {
  if (!grid.periodic[a])
    return d;
  const double len = double(grid.upper[a] - grid.lower[a]);
  return d - len * std::round(d / len);
}

// --- probes: Shepard-normalised SPH interpolation of the fluid at a point ----------------------
//   f(x) = sum_b V_b f_b W(x - x_b) / sum_b V_b W(x - x_b)   over fluid particles b
// (MODEL.md sec. 3, Eq. 2, normalised so that a constant is reproduced next to walls and free
// surfaces), over the fluid, or over the biofilm in a solid case. Brute force over the particles,
// with minimum images on periodic axes: probes are few and sampled rarely. The normalising sum is
// reported; 0 means no fluid within 2h (the values are then NaN).

template <class T, int Dim>
std::vector<double>
probe_sample(const kernels::ParticleBuffer<T, Dim>& buf, const kernels::SmoothingKernel<T, Dim>& w,
             const kernels::GridSpec<T, Dim>& grid, const std::array<double, 3>& x,
             const std::vector<std::string>& fields,
             const physics::PressureReference<Dim>& reference) {
  std::vector<double> sums(1, 0.0);
  for (const auto& f : fields)
    sums.resize(sums.size() + (f == "velocity" ? Dim : 1), 0.0);
  const auto phase = buf.template span<fld::PhaseTag>();
  const auto m = buf.template span<fld::Mass>();
  const auto rho = buf.template span<fld::Density>();
  const double support2 = double(w.support()) * double(w.support());
  for (std::size_t b = 0; b < buf.size(); ++b) {
    if (phase[b] == std::uint8_t(kernels::Phase::wall))
      continue;
    double r2 = 0;
    for (int a = 0; a < Dim; ++a) {
      const double d =
          nearest_image(grid, a, x[a] - double(buf.template span<fld::Position>(a)[b]));
      r2 += d * d;
    }
    if (r2 >= support2)
      continue;
    const double vw = double(m[b]) / double(rho[b]) * double(w(T(r2)).w);
    sums[0] += vw;
    std::size_t k = 1;
    for (const auto& f : fields) {
      if (f == "velocity")
        for (int d = 0; d < Dim; ++d)
          sums[k++] += vw * double(buf.template span<fld::Velocity>(d)[b]);
      else if (f == "pressure")
        sums[k++] += vw * pressure_of(buf, b, reference);
      else
        sums[k++] += vw * double(rho[b]);
    }
  }
  for (std::size_t k = 1; k < sums.size(); ++k)
    sums[k] = sums[0] > 0 ? sums[k] / sums[0] : std::numeric_limits<double>::quiet_NaN();
  return sums;
}

std::string probe_header(const io::Probe& p, int dim) {
  std::string h = "time [s],point,x [m],y [m]";
  if (dim == 3)
    h += ",z [m]";
  for (const auto& f : p.fields) {
    if (f == "velocity") {
      for (int d = 0; d < dim; ++d)
        h += std::string(",velocity_") + "xyz"[d] + " [m/s]";
    } else if (f == "pressure") {
      h += ",pressure [Pa]";
    } else {
      h += ",density [kg/m^3]";
    }
  }
  return h + ",shepard_sum [1]";
}

// --- checkpoints: every field of the buffer, raw, plus the cell keys and the clocks ---------

template <class V>
io::ArrayType array_type() {
  if constexpr (std::is_same_v<V, float>)
    return io::ArrayType::f32;
  else if constexpr (std::is_same_v<V, double>)
    return io::ArrayType::f64;
  else if constexpr (std::is_same_v<V, std::uint8_t>)
    return io::ArrayType::u8;
  else
    return io::ArrayType::u64;
}

template <class V>
io::CheckpointArray raw_array(const std::string& name, std::span<const V> values) {
  io::CheckpointArray a{name, array_type<V>(), {}};
  a.bytes.resize(values.size_bytes());
  std::memcpy(a.bytes.data(), values.data(), values.size_bytes());
  return a;
}

template <class V>
void restore_array(const io::Checkpoint& c, const std::string& name, std::span<V> out) {
  const auto& a = c.array(name);
  if (a.type != array_type<V>() || a.bytes.size() != out.size_bytes())
    throw io::CheckpointError("checkpoint array " + name + " does not match this run (" +
                              std::to_string(a.count()) + " values for " +
                              std::to_string(out.size()) + " particles)");
  std::memcpy(out.data(), a.bytes.data(), a.bytes.size());
}

template <class T, int Dim, class... Tags>
void for_each_field(kernels::FieldList<Tags...>, auto&& f) {
  (f(Tags{}), ...);
}

std::string seconds_text(double s) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(s < 10 ? 1 : 0) << s << " s";
  return o.str();
}

template <class T, int Dim>
RunSummary run(const io::Case& c, const RunOptions& opt) {
  auto s = make_setup<T, Dim>(c);
  kernels::ParticleBuffer<T, Dim> buf;
  s.set.write(buf);
  kernels::CellList<T, Dim> cells(s.grid);
  std::unique_ptr<graph::ThreadLimit> limit;
  if (opt.threads > 0)
    limit = std::make_unique<graph::ThreadLimit>(opt.threads);
  const auto hydrostatic = set_hydrostatic_start(buf, c, s.model.fluid);
  if (c.reference_pressure == "hydrostatic")
    s.solid.ambient_pressure = s.coupled.ambient_pressure = hydrostatic;
  if (c.hydrostatic_split)
    s.model.hydrostatic_split = s.solid.hydrostatic_split = s.coupled.hydrostatic_split =
        hydrostatic;
  const auto tip = find_tip(buf, c);
  graph::VelocityVerlet<T, Dim> vv(buf, cells, s.integrator_settings());
  s.install(vv);
  const auto rule = s.time_step_rule(c.time_step_safety);
  const auto solid_rule = s.solid_time_step_rule(c.time_step_safety);
  // what the hydrostatic split takes off the stored pressures now, given back in the output
  auto reference = [&] { return s.model.body_force().reference(vv.time()); };
  if (opt.progress)
    for (const auto& n : c.notes)
      *opt.progress << "note: " << n << "\n";
  if (opt.progress && s.has_solid) {
    for (const auto& w : s.solid.solid.warnings(Dim))
      *opt.progress << "warning: " << w << "\n";
    // The total-Lagrangian sums take solid neighbours only: a solid that no anchored particles
    // hold falls through the walls.
    auto any = [&](auto pred) { return std::any_of(c.geometry.begin(), c.geometry.end(), pred); };
    if (c.formulation == "total_lagrangian" &&
        any([](const io::GeometryItem& g) { return g.type == "walls"; }) &&
        !any([](const io::GeometryItem& g) { return g.anchored && g.phase == "biofilm"; }))
      *opt.progress << "warning: solid.formulation = \"total_lagrangian\": walls do not act on "
                       "the solid and no biofilm [[geometry]] is anchored (anchored = true), so "
                       "nothing holds it against the walls (docs/solid.md)\n";
  }

  const double out_every = c.output_every > 0 ? c.output_every : c.end_time;
  const double mon_every = c.monitor_every > 0 ? c.monitor_every : out_every;
  const double chk_every = c.checkpoint_every > 0 ? c.checkpoint_every : 0;
  double next_out = out_every, next_mon = mon_every, next_chk = chk_every;
  double last_dt = 0, last_snapshot = -1, last_monitor = -1;
  // the tip's displacement at the last monitor sample (NaN before the first): tip_speed is its
  // mean speed since then, which averages out the surface particles' rattle in the flow
  std::array<double, Dim> last_tip;
  last_tip.fill(std::numeric_limits<double>::quiet_NaN());
  double last_tip_time = -1;
  double holding_since = -1; // since when the phase's stop rule holds (-1: it does not)
  std::uint64_t snapshots_before = 0;
  std::map<std::string, double> probe_next; // next sample time per probe
  std::size_t phase_index = 0;              // the [[phase]] running now
  double phase_start = 0;
  // The running phase's flux drive, if it has one (physics/flux_drive.hpp).
  auto drive_params = [&](const io::RunPhase& ph) {
    physics::FluxDriveParams p;
    p.axis = ph.flux_axis;
    p.flux = ph.flux;
    p.relaxation = ph.flux_relaxation;
    p.length = c.domain_upper[std::size_t(p.axis)] - c.domain_lower[std::size_t(p.axis)];
    p.rho0 = c.fluid_density;
    p.validate(Dim);
    return p;
  };
  std::optional<physics::FluxDrive> drive;
  auto make_drive = [&](double applied) {
    drive.reset();
    if (phase_index < c.phases.size() && c.phases[phase_index].has_flux())
      drive.emplace(drive_params(c.phases[phase_index]), applied);
  };
  // the monitor's flux columns: along the axis of the first phase with a drive
  const auto flux_phase = std::find_if(c.phases.begin(), c.phases.end(),
                                       [](const io::RunPhase& p) { return p.has_flux(); });
  std::optional<physics::FluxDrive> flux_meter;
  if (flux_phase != c.phases.end())
    flux_meter.emplace(drive_params(*flux_phase));
  const int flux_axis = flux_meter ? flux_meter->params().axis : 0;

  const std::string precision = std::is_same_v<T, float> ? "float" : "double";
  const auto checkpoint_path = opt.output / (c.name + "_checkpoint.h5");
  auto save_checkpoint = [&] {
    io::Checkpoint k;
    k.text["case"] = c.fingerprint();
    k.text["precision"] = precision;
    k.text["biosph_version"] = BIOSPH_VERSION;
    k.counts["dimension"] = Dim;
    k.counts["particles"] = buf.size();
    const auto st = vv.state();
    k.reals["time"] = st.time;
    k.reals["moved"] = st.moved;
    k.counts["steps"] = st.steps;
    k.counts["steps_since_rebuild"] = st.steps_since_rebuild;
    k.counts["rebuilds"] = st.rebuilds;
    k.reals["next_output"] = next_out;
    k.reals["next_monitor"] = next_mon;
    k.reals["next_checkpoint"] = next_chk;
    k.reals["last_dt"] = last_dt;
    k.counts["snapshots"] = snapshots_before;
    for (const auto& [name, t] : probe_next)
      k.reals["next_probe." + name] = t;
    k.counts["phase"] = phase_index;
    k.reals["phase_start"] = phase_start;
    k.reals["last_tip_time"] = last_tip_time;
    k.reals["holding_since"] = holding_since;
    for (int a = 0; a < Dim; ++a)
      k.reals["last_tip." + std::to_string(a)] = last_tip[std::size_t(a)];
    if (drive)
      k.reals["flux_drive"] = drive->applied();
    for_each_field<T, Dim>(kernels::AllFields{}, [&](auto tag) {
      using Tag = decltype(tag);
      for (int comp = 0; comp < Tag::components(Dim); ++comp) {
        const auto span = buf.template span<Tag>(comp);
        k.arrays.push_back(raw_array(
            std::string(Tag::name) + "." + std::to_string(comp),
            std::span<const typename decltype(span)::element_type>(span.data(), span.size())));
      }
    });
    k.arrays.push_back(raw_array("cell_keys", std::span<const std::uint64_t>(cells.sorted_keys())));
    io::write_checkpoint(checkpoint_path, k);
  };

  if (!opt.resume.empty()) {
    const auto k = io::read_checkpoint(opt.resume);
    auto refuse = [&](const std::string& why) {
      throw io::CheckpointError(opt.resume.string() + ": cannot continue this case: " + why);
    };
    if (k.string("precision") != precision)
      refuse("it was written in " + k.string("precision") + ", the case runs in " + precision);
    if (k.count("dimension") != Dim)
      refuse("it is " + std::to_string(k.count("dimension")) + "D, the case is " +
             std::to_string(Dim) + "D");
    if (k.string("biosph_version") != BIOSPH_VERSION)
      refuse("it was written by biosph " + k.string("biosph_version") + ", this is " +
             BIOSPH_VERSION);
    // names the first differing line, so the user sees which parameter changed
    if (const auto why = c.fingerprint_mismatch(k.string("case")); !why.empty())
      refuse("the case differs (" + why +
             "); only run.end_time, run.max_steps and output.* may change");
    if (k.count("particles") != buf.size())
      refuse("it holds " + std::to_string(k.count("particles")) + " particles, the case " +
             std::to_string(buf.size()));
    for_each_field<T, Dim>(kernels::AllFields{}, [&](auto tag) {
      using Tag = decltype(tag);
      for (int comp = 0; comp < Tag::components(Dim); ++comp) {
        const std::string name = std::string(Tag::name) + "." + std::to_string(comp);
        // A checkpoint written before the solid could be sub-cycled (2026-12-21) has no
        // interface_acceleration; nothing wrote it in those runs, so it goes on as zeros.
        if (std::is_same_v<Tag, fld::InterfaceAcceleration> && !k.has_array(name)) {
          const auto zeros = buf.template span<Tag>(comp);
          std::fill(zeros.begin(), zeros.end(), T(0));
          continue;
        }
        restore_array(k, name, buf.template span<Tag>(comp));
      }
    });
    const auto& keys = k.array("cell_keys");
    std::vector<std::uint64_t> sorted(keys.count());
    std::memcpy(sorted.data(), keys.bytes.data(), keys.bytes.size());
    if (sorted.size() != buf.size())
      refuse("its cell keys do not match its particles");
    typename graph::VelocityVerlet<T, Dim>::State st;
    st.time = k.real("time");
    st.moved = k.real("moved");
    st.steps = k.count("steps");
    st.steps_since_rebuild = k.count("steps_since_rebuild");
    st.rebuilds = k.count("rebuilds");
    if (k.format == io::checkpoint_format) {
      cells.restore(std::move(sorted), buf.generation());
    } else {
      // keys of an older layout: sort afresh, as a rebuild between steps would
      cells.rebuild(buf, graph::parallel_chunks());
      st.moved = 0;
      st.steps_since_rebuild = 0;
      ++st.rebuilds;
      if (opt.progress)
        *opt.progress << "warning: " << opt.resume.string() << " is of checkpoint format "
                      << k.format << " (this build writes " << io::checkpoint_format
                      << "): its particles are sorted afresh, so the run goes on equal to "
                         "round-off, not bit for bit\n";
    }
    vv.resume(st);
    // output.* may differ from the run being continued: an interval that changed (or a
    // checkpoint interval the first run did not have) restarts on its own multiples after t.
    // An unchanged interval keeps its stored time, so the continuation stays bit for bit.
    const double t0 = st.time;
    auto reschedule = [t0](double next, double every) {
      if (!(every > 0) || (next > t0 * (1 + 1e-12) && next <= t0 + every * (1 + 1e-9)))
        return next;
      return (std::floor(t0 / every * (1 + 1e-12)) + 1) * every;
    };
    next_out = reschedule(k.real("next_output"), out_every);
    next_mon = reschedule(k.real("next_monitor"), mon_every);
    next_chk = reschedule(k.real("next_checkpoint"), chk_every);
    last_dt = k.real("last_dt");
    snapshots_before = k.count("snapshots");
    for (const auto& p : c.probes)
      if (k.reals.count("next_probe." + p.name))
        probe_next[p.name] = k.real("next_probe." + p.name);
    phase_index = std::size_t(k.count("phase"));
    phase_start = k.real("phase_start");
    if (k.reals.count("holding_since"))
      holding_since = k.real("holding_since");
    if (k.reals.count("last_tip_time")) {
      last_tip_time = k.real("last_tip_time");
      for (int a = 0; a < Dim; ++a)
        last_tip[std::size_t(a)] = k.real("last_tip." + std::to_string(a));
    }
    make_drive(k.reals.count("flux_drive") ? k.real("flux_drive") : 0.0);
    last_snapshot = last_monitor = st.time; // the run that wrote it wrote both at this time
  } else {
    vv.initialise();
  }

  io::SnapshotSeries series(opt.output, c.name, c.describe());
  if (snapshots_before > 0)
    series.adopt(std::size_t(snapshots_before), snapshot_fields(buf, c.output_fields, reference()));
  const auto monitor_path = opt.output / (c.name + "_monitor.csv");
  const bool append = !opt.resume.empty() && std::filesystem::exists(monitor_path);
  std::ofstream monitor(monitor_path, append ? std::ios::app : std::ios::trunc);
  if (!monitor)
    throw io::OutputError(monitor_path.string() + ": cannot open for writing");
  const char* per = Dim == 2 ? "/m" : "";
  if (!append) {
    monitor << "time [s],step,dt [s],kinetic_energy [J" << per << "],max_speed [m/s],fluid_mass [kg"
            << per << "],biofilm_mass [kg" << per << "],detached_mass [kg" << per
            << "],particles,biofilm_max_speed [m/s]";
    for (int a = 0; a < Dim; ++a)
      monitor << ",tip_displacement_" << char('x' + a) << " [m]";
    monitor << ",tip_speed [m/s]";
    if (flux_meter)
      monitor << ",fluid_flux_" << char('x' + flux_axis) << (Dim == 2 ? " [m^2/s]" : " [m^3/s]")
              << ",drive_" << char('x' + flux_axis) << " [m/s^2]";
    monitor << "\n";
  }
  monitor.precision(17);
  struct Monitored {
    double kinetic_energy, max_speed, biofilm_max_speed, tip_speed;
  };
  auto unwrap = [&](int a, double displacement, double previous) {
    const double ref = std::isnan(previous) ? 0.0 : previous;
    return ref + nearest_image(s.grid, a, displacement - ref);
  };
  auto write_monitor = [&]() -> Monitored {
    double ke = 0, vmax = 0, vmax_biofilm = 0;
    std::array<double, Dim> tip_displacement;
    tip_displacement.fill(std::numeric_limits<double>::quiet_NaN());
    std::array<double, 4> phase_mass{}; // by kernels::Phase
    const auto phase = buf.template span<fld::PhaseTag>();
    const auto m = buf.template span<fld::Mass>();
    for (std::size_t i = 0; i < buf.size(); ++i) {
      phase_mass[std::min<std::size_t>(phase[i], 3)] += double(m[i]);
      if (phase[i] == std::uint8_t(kernels::Phase::wall))
        continue; // kinetic energy and speed of everything that moves freely
      double v2 = 0;
      for (int d = 0; d < Dim; ++d)
        v2 += double(buf.template span<fld::Velocity>(d)[i]) *
              double(buf.template span<fld::Velocity>(d)[i]);
      ke += 0.5 * double(m[i]) * v2;
      vmax = std::max(vmax, std::sqrt(v2));
      if (phase[i] == std::uint8_t(kernels::Phase::biofilm))
        vmax_biofilm = std::max(vmax_biofilm, std::sqrt(v2));
      if (tip && buf.template span<fld::Id>()[i] == tip->id)
        for (int a = 0; a < Dim; ++a)
          // The image nearest the previous sample's displacement (the start's at the first):
          // a tip that crosses a periodic face, however often, has not moved by the period.
          // Right while it moves less than half the period between two samples.
          tip_displacement[a] = unwrap(
              a, double(buf.template span<fld::Position>(a)[i]) - tip->start[a], last_tip[a]);
    }
    double tip_speed = std::numeric_limits<double>::quiet_NaN(), moved2 = 0;
    if (vv.time() > last_tip_time) {
      for (int a = 0; a < Dim; ++a)
        moved2 += std::pow(tip_displacement[a] - last_tip[a], 2);
      tip_speed = std::sqrt(moved2) / (vv.time() - last_tip_time);
    }
    last_tip = tip_displacement;
    last_tip_time = last_monitor = vv.time();
    monitor << vv.time() << "," << vv.steps() << "," << last_dt << "," << ke << "," << vmax << ","
            << phase_mass[std::size_t(kernels::Phase::fluid)] << ","
            << phase_mass[std::size_t(kernels::Phase::biofilm)] << ","
            << phase_mass[std::size_t(kernels::Phase::detached)] << "," << buf.size() << ","
            << vmax_biofilm;
    for (int a = 0; a < Dim; ++a)
      monitor << "," << tip_displacement[a];
    monitor << "," << tip_speed;
    if (flux_meter)
      monitor << "," << flux_meter->flux(buf) << "," << vv.drive()[std::size_t(flux_axis)];
    monitor << "\n";
    monitor.flush();
    if (!monitor)
      throw io::OutputError(monitor_path.string() + ": write failed (is the disk full?)");
    return {ke, vmax, vmax_biofilm, tip_speed};
  };
  // probes: one CSV each, appended on a restart
  struct ProbeOutput {
    const io::Probe* probe;
    std::ofstream csv;
    double every;
  };
  std::vector<ProbeOutput> probes;
  const auto kernel = s.model.kernel();
  for (const auto& p : c.probes) {
    const auto path = opt.output / (c.name + "_probe_" + p.name + ".csv");
    const bool app = !opt.resume.empty() && std::filesystem::exists(path);
    ProbeOutput po{&p, std::ofstream(path, app ? std::ios::app : std::ios::trunc),
                   p.every > 0 ? p.every : mon_every};
    if (!po.csv)
      throw io::OutputError(path.string() + ": cannot open for writing");
    po.csv.precision(17);
    if (!app)
      po.csv << probe_header(p, Dim) << "\n";
    if (!probe_next.count(p.name))
      probe_next[p.name] = vv.time();
    probes.push_back(std::move(po));
  }
  std::map<std::string, double> probe_last; // last sample time per probe (this process)
  // force: sample now (the first and the last state), unless already sampled at this time
  auto sample_probes = [&](bool force) {
    for (auto& po : probes) {
      double& next = probe_next[po.probe->name];
      const auto last = probe_last.find(po.probe->name);
      if (force && last != probe_last.end() && last->second >= vv.time())
        continue;
      if (!force && vv.time() < next * (1 - 1e-12))
        continue;
      probe_last[po.probe->name] = vv.time();
      while (next <= vv.time() * (1 + 1e-12))
        next += po.every;
      for (std::size_t i = 0; i < po.probe->points.size(); ++i) {
        const auto& x = po.probe->points[i];
        const auto v = probe_sample(buf, kernel, s.grid, x, po.probe->fields, reference());
        po.csv << vv.time() << "," << i;
        for (int a = 0; a < Dim; ++a)
          po.csv << "," << x[a];
        for (std::size_t k = 1; k < v.size(); ++k)
          po.csv << "," << v[k];
        po.csv << "," << v[0] << "\n";
      }
      po.csv.flush();
      if (!po.csv)
        throw io::OutputError(c.name + "_probe_" + po.probe->name +
                              ".csv: write failed (is the disk full?)");
    }
  };
  auto snapshot = [&] {
    series.write(vv.time(), vv.steps(), buf.size(),
                 snapshot_fields(buf, c.output_fields, reference()));
    last_snapshot = vv.time();
    snapshots_before = series.count();
  };

  RunSummary r;
  r.particles = buf.size();
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  // [[phase]]: each sets its walls' velocity when it starts; it ends after its duration, when
  // its stop rule holds at a monitor sample, or at run.end_time. No phases: one phase.
  auto start_phase = [&] {
    const auto& ph = c.phases[phase_index];
    phase_start = vv.time();
    holding_since = -1;
    // the accelerations of the last step hold the drive it ran with (none, or the last phase's)
    make_drive(ph.has_flux() ? vv.drive()[std::size_t(ph.flux_axis)] : 0.0);
    if (!ph.walls.empty()) {
      const auto [first, last] = s.ids.at(ph.walls);
      const auto id = buf.template span<fld::Id>();
      for (std::size_t i = 0; i < buf.size(); ++i)
        if (id[i] >= first && id[i] < last)
          for (int d = 0; d < Dim; ++d) {
            buf.template span<fld::Velocity>(d)[i] = T(ph.wall_velocity[d]);
            buf.template span<fld::MirrorVelocity>(d)[i] = T(ph.wall_velocity[d]);
          }
    }
    if (opt.progress)
      *opt.progress << (vv.time() > 0 ? "\n" : "") << "  phase \"" << ph.name
                    << "\" starts at t = " << vv.time() << " s\n";
  };
  bool phases_done = false;
  auto end_phase = [&] { // true when the run is over
    if (++phase_index >= c.phases.size()) {
      phases_done = true;
      return;
    }
    start_phase();
  };
  auto phase_end_time = [&] {
    if (c.phases.empty() || c.phases[phase_index].duration <= 0)
      return c.end_time;
    return std::min(c.end_time, phase_start + c.phases[phase_index].duration);
  };
  auto stop_rule_holds = [&](const Monitored& m) {
    if (c.phases.empty() || c.phases[phase_index].stop_when.empty())
      return false;
    const auto& ph = c.phases[phase_index];
    // A body at rest when the phase starts (the plate has just begun to move) would meet a
    // "< X" rule at once; min_duration holds the rule back.
    if (vv.time() <= phase_start + ph.min_duration)
      return false;
    const double q = ph.stop_quantity == "kinetic_energy" ? m.kinetic_energy
                     : ph.stop_quantity == "max_speed"    ? m.max_speed
                     : ph.stop_quantity == "tip_speed"    ? m.tip_speed
                                                          : m.biofilm_max_speed;
    // stop_hold: the rule must hold at every sample from holding_since on, for that long (a
    // quantity with noise on it dips below the bound now and then before it stays there)
    if (!(q < ph.stop_below)) {
      holding_since = -1;
      return false;
    }
    if (holding_since < 0)
      holding_since = vv.time();
    return vv.time() >= holding_since + ph.stop_hold * (1 - 1e-12);
  };

  if (opt.resume.empty()) {
    if (!c.phases.empty())
      start_phase();
    snapshot();
    write_monitor();
    sample_probes(true);
  }
  if (!c.phases.empty() && phase_index >= c.phases.size())
    phases_done = true; // a checkpoint written after the last phase
  double next_progress = 1.0;
  const std::uint64_t first_step = vv.steps();
  const double first_time = vv.time();
  while (vv.time() < c.end_time * (1 - 1e-12) && !phases_done) {
    if (opt.interrupt && opt.interrupt->load()) {
      r.interrupted = true;
      break;
    }
    if (c.max_steps > 0 && vv.steps() >= c.max_steps)
      break;
    // The monitor reports the rule's step (Eq. 40), not the shortened last step before an
    // output time, which would read as a step size the run never used.
    last_dt = vv.suggest_dt(rule);
    double dt = last_dt;
    double target = std::min({phase_end_time(), next_out, next_mon});
    if (chk_every > 0)
      target = std::min(target, next_chk);
    if (vv.time() + dt > target)
      dt = target - vv.time();
    vv.set_drive(drive ? drive->update(buf) : std::array<double, 3>{});
    vv.step(dt, s.sub_cycles() ? s.coupled.substeps(dt, vv.suggest_dt(solid_rule)) : 1);
    const double t = vv.time();
    bool phase_over =
        !c.phases.empty() && t >= phase_end_time() * (1 - 1e-12) && phase_end_time() < c.end_time;
    if (t >= next_mon * (1 - 1e-12)) {
      phase_over = stop_rule_holds(write_monitor()) || phase_over;
      next_mon += mon_every;
    }
    if (t >= next_out * (1 - 1e-12)) {
      snapshot();
      next_out += out_every;
    }
    sample_probes(false);
    if (phase_over)
      end_phase();
    if (chk_every > 0 && t >= next_chk * (1 - 1e-12)) {
      next_chk += chk_every;
      save_checkpoint();
    }
    if (opt.progress && elapsed() > next_progress) {
      next_progress = elapsed() + 1.0;
      const double rate = double(vv.steps() - first_step) / elapsed();
      const double speed = (t - first_time) / elapsed(); // simulated s per wall s
      const double eta = speed > 0 ? (c.end_time - t) / speed : 0;
      *opt.progress << "\r  t = " << std::setprecision(4) << t << " / " << c.end_time << " s, step "
                    << vv.steps() << ", " << std::setprecision(3) << rate << " steps/s, ETA "
                    << seconds_text(eta) << "    " << std::flush;
    }
  }
  if (opt.progress && elapsed() > 1.0)
    *opt.progress << "\n";
  // the last state is always written (end time, step limit or interrupt)
  if (last_snapshot < vv.time())
    snapshot();
  if (last_monitor < vv.time())
    write_monitor();
  if (vv.time() > first_time)
    sample_probes(true);
  save_checkpoint(); // the end, the step limit or the interrupt: a run can always continue
  r.simulated_time = vv.time();
  r.steps = vv.steps() - first_step;
  r.checkpoint = checkpoint_path;
  r.wall_seconds = elapsed();
  r.snapshots = series.count();
  r.xdmf = series.xdmf_path();
  r.monitor = monitor_path;
  return r;
}

template <class T>
RunSummary run_precision(const io::Case& c, const RunOptions& o) {
  return c.dimension == 3 ? run<T, 3>(c, o) : run<T, 2>(c, o);
}

template <class... Tags>
int components(kernels::FieldList<Tags...>, int dim) {
  return (Tags::components(dim) + ...);
}

template <int Dim>
CaseEstimate estimate(const io::Case& c) {
  auto s = make_setup<double, Dim>(c);
  CaseEstimate e;
  e.fluid = s.set.count(kernels::Phase::fluid);
  e.walls = s.set.count(kernels::Phase::wall);
  e.biofilm = s.set.count(kernels::Phase::biofilm);
  const auto rule = s.time_step_rule(c.time_step_safety);
  e.sound_speed = rule.sound_speed;
  double g = 0;
  for (int a = 0; a < Dim; ++a)
    g += double(s.model.g[a]) * double(s.model.g[a]);
  e.dt = physics::stable_time_step(rule, c.max_speed, std::sqrt(g));
  e.steps = std::ceil(c.end_time / e.dt);
  const double n = double(e.fluid + e.walls + e.biofilm);
  // a sub-cycled solid's substeps count as that many more steps of its particles
  double work = n;
  if (s.sub_cycles()) {
    e.solid_substeps = s.coupled.substeps(
        e.dt, physics::stable_time_step(s.solid_time_step_rule(c.time_step_safety), c.max_speed,
                                        std::sqrt(g)));
    work += double(e.biofilm) * (e.solid_substeps - 1);
  }
  const int comps = components(kernels::AllFields{}, Dim); // every field, a value each
  e.memory_bytes = n * comps * (c.precision == "float" ? 4 : 8);
  // measured on the 2-core AVX-512 machine (2 threads, double; docs/fluid.md, docs/solid.md,
  // docs/fsi.md; a 2-core AVX2 machine ran bench_fsi 3.3 times slower):
  // fluid 3D ~1.5e6, 2D ~9.7e6 particle-steps/s; solid 3D ~0.64e6, 2D ~4.75e6; coupled 2D
  // ~5.2e6 (3D not measured: the solid's rate); float about 1.7x
  double rate = s.is_coupled() ? (Dim == 3 ? 0.64e6 : 5.2e6)
                : s.has_solid  ? (Dim == 3 ? 0.64e6 : 4.75e6)
                               : (Dim == 3 ? 1.5e6 : 9.7e6);
  if (c.precision == "float")
    rate *= 1.7;
  e.seconds = work * e.steps / rate;
  return e;
}

} // namespace

RunSummary run_case(const io::Case& c, const RunOptions& options) {
  return c.precision == "float" ? run_precision<float>(c, options)
                                : run_precision<double>(c, options);
}

CaseEstimate estimate_case(const io::Case& c) {
  return c.dimension == 3 ? estimate<3>(c) : estimate<2>(c);
}

} // namespace biosph::tools
