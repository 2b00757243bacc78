#pragma once
// The fluid-solid interface module (MODEL.md sec. 7), a coupling: it runs when a case has both
// fluid and biofilm particles and requires the fluid and solid modules. It makes the fluid see
// the solid's particles as moving dummy walls (m_w = rho_f0 V_s, p_w, rho_w, v_w from the wall
// extrapolation) and gives the solid the exact opposite of their pair forces on the fluid.
// Stage order inside the forces pipeline: fluid momentum, interface force, solid momentum,
// prescribed motion (a clamped particle stays put whatever the fluid does). With sub_cycle the
// solid's stages run in substeps of their own (graph/integrator.hpp), and the interface force
// goes to InterfaceAcceleration instead of adding to the solid's.
// Its keys sit in [solid], where case files have always had them.

#include "biosph/physics/fluid_module.hpp"
#include "biosph/physics/interface.hpp"
#include "biosph/physics/module.hpp"
#include "biosph/physics/solid_module.hpp"

namespace biosph::physics {

struct InterfaceParams {
  bool viscous_coupling = true;       ///< the fluid's shear acts on the solid (MODEL.md sec. 7)
  bool interface_acceleration = true; ///< a_s in an interface solid's Eq. 28 (MODEL.md sec. 6)
  bool sub_cycle = false;             ///< the solid takes steps of its own rule (docs/fsi.md)

  static const schema::Table<InterfaceParams>& table() {
    using namespace schema;
    using I = InterfaceParams;
    static const Table<I> t{
        "solid",
        {flag("viscous_coupling", &I::viscous_coupling,
              "the fluid's viscous force acts on the solid, not only its pressure (MODEL.md "
              "sec. 7; false is the paper's Eq. 29 and does not conserve momentum)"),
         flag("interface_acceleration", &I::interface_acceleration,
              "Eq. 28 at an interface solid uses its own (lagged) acceleration; false drops it, "
              "against the feedback that a solid much lighter than the fluid makes of it "
              "(MODEL.md sec. 6)"),
         flag("sub_cycle", &I::sub_cycle,
              "the solid takes steps of its own Eq. 40 rule, as many as fit in each of the "
              "fluid's (r-RESPA; docs/fsi.md, \"Sub-cycling the solid\"); for a solid much "
              "stiffer than the fluid is fast; needs both a fluid and a biofilm")}};
    return t;
  }
};

struct InterfaceModule {
  static constexpr const char* name = "interface";
  using params_type = InterfaceParams;
  InterfaceParams params;

  static bool enabled(const CaseShape& s) { return s.has_fluid && s.has_solid; }

  std::vector<schema::Problem> check(const CaseShape& s) const {
    if (params.sub_cycle && !enabled(s))
      return {{"solid.sub_cycle",
               "sub-cycles the solid within the fluid's step, so it needs both a fluid and a "
               "biofilm in the geometry; this case has " +
                   std::string(s.has_fluid ? "no biofilm" : "no fluid")}};
    return {};
  }
  static std::vector<std::string> snapshot_fields() { return {}; }
  static std::vector<std::string> monitor_quantities() { return {}; }

  template <kernels::Real T, int Dim>
  void prepare(ModelContext<T, Dim>& ctx) const {
    ctx.solids_are_walls = true;
    ctx.solid_wall_acceleration = params.interface_acceleration;
    ctx.sub_cycle_solid = params.sub_cycle;
    // a flux drive's pressure gradient pushes on the solid's volume
    if (const auto* fluid = ctx.template find<FluidModule>())
      if (const auto* solid = ctx.template find<SolidModule>())
        ctx.body_force.solid_drive_scale = fluid->rho0 / solid->rho0;
  }

  template <class Integrator, kernels::Real T, int Dim>
  void install(Integrator& vv, const ModelContext<T, Dim>& ctx) const {
    const auto* fluid_module = ctx.template find<FluidModule>();
    if (!fluid_module)
      throw std::logic_error("the interface module needs the fluid module");
    const auto fluid = FluidModule{*fluid_module}.resolved(ctx);
    const auto w = ctx.disc.kernel();
    if (params.sub_cycle) {
      namespace f = physics::field;
      vv.add_force_stage(
          InterfaceForceStage<T, Dim, f::InterfaceAcceleration>{w, fluid, params.viscous_coupling});
      vv.add_force_stage(PrescribedMotion<T, Dim, f::InterfaceAcceleration>{});
    } else {
      vv.add_force_stage(InterfaceForceStage<T, Dim>{w, fluid, params.viscous_coupling});
    }
  }
};

} // namespace biosph::physics
