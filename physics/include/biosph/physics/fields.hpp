#pragma once
// The fields of the fluid, solid and interface modules (kernels/fields.hpp has the core ones
// every model holds). A module's fields live with its physics; a buffer holds one once a stage
// that declares it is added to a pipeline, or the model adds the module's list. The namespace
// also sees the core tags, so `physics::field::Position` and `physics::field::Stress` both work.

#include "biosph/kernels/fields.hpp"

namespace biosph::physics::field {

using namespace biosph::kernels::field;
using kernels::FieldKind;
using kernels::field::Field;

// clang-format off
// the solid's stress (MODEL.md sec. 6), and the fluid's viscous stress in its stress form
struct Stress           : Field<Shape::symmetric_tensor> { static constexpr const char* name = "deviatoric_stress"; static constexpr const char* units = "Pa"; };
struct StressRate       : Field<Shape::symmetric_tensor> { static constexpr const char* name = "deviatoric_stress_rate"; static constexpr const char* units = "Pa/s"; };
// the solid (physics/solid.hpp, total_lagrangian.hpp)
struct ReferencePressure: Field<Shape::scalar>           { static constexpr const char* name = "reference_pressure"; static constexpr const char* units = "Pa"; };
struct ArtificialStress : Field<Shape::symmetric_tensor> { static constexpr const char* name = "artificial_stress"; static constexpr const char* units = "Pa m^6/kg^2"; };
struct GradientCorrection : Field<Shape::tensor>         { static constexpr const char* name = "gradient_correction"; static constexpr const char* units = "1"; };
struct StressTerm       : Field<Shape::tensor>           { static constexpr const char* name = "stress_term"; static constexpr const char* units = "Pa m^6/kg^2"; };
// the total-Lagrangian solid: X where the particle was made, F = dx/dX
struct ReferencePosition: Field<Shape::vector>           { static constexpr const char* name = "reference_position"; static constexpr const char* units = "m"; using initial_copy_of = Position; };
struct DeformationGradient : Field<Shape::tensor>        { static constexpr const char* name = "deformation_gradient"; static constexpr const char* units = "1"; static constexpr bool initial_identity = true; };
// a wall or solid particle as the fluid sees it (MODEL.md sec. 7): v_w, p_w and rho_w
struct MirrorVelocity   : Field<Shape::vector>           { static constexpr const char* name = "mirror_velocity"; static constexpr const char* units = "m/s"; using initial_copy_of = Velocity; };
struct InterfacePressure: Field<Shape::scalar>           { static constexpr const char* name = "interface_pressure"; static constexpr const char* units = "Pa"; };
struct InterfaceDensity : Field<Shape::scalar>           { static constexpr const char* name = "interface_density"; static constexpr const char* units = "kg/m^3"; };
// the fluid's force on a solid particle per unit mass, kept apart when the solid is sub-cycled
struct InterfaceAcceleration : Field<Shape::vector>      { static constexpr const char* name = "interface_acceleration"; static constexpr const char* units = "m/s^2"; };
// clang-format on

} // namespace biosph::physics::field
