#pragma once
// Field tags: every per-particle quantity has a tag type that says its name, its value kind and
// how many components it has in Dim dimensions. Buffers and views are indexed by tag, never by a
// string or an integer, so a typo is a compile error and a hot loop does no look-up.

#include <concepts>
#include <cstdint>
#include <type_traits>

namespace biosph::kernels {

/// What a particle is (MODEL.md secs. 7-9). Stored as one byte per particle.
enum class Phase : std::uint8_t { fluid = 0, biofilm = 1, wall = 2, detached = 3 };

/// Bits of field::Flags.
namespace flag {
/// The particle's velocity is prescribed: no force changes it (a clamped root, a driven end).
inline constexpr std::uint8_t prescribed = 1;
/// A solid particle with a fluid particle in its support (MODEL.md sec. 7); the wall
/// extrapolation sets it afresh every step.
inline constexpr std::uint8_t fluid_interface = 2;
} // namespace flag

/// Storage kind of a field: the simulation's Real, or a fixed integer type.
enum class FieldKind { real, u8, u64 };

namespace field {

/// How many components a field has: one, one per axis, a symmetric tensor, a full tensor.
enum class Shape { scalar, vector, symmetric_tensor, tensor };

// Symmetric tensors are stored by components: 3D xx yy zz xy yz zx; 2D xx yy xy zz (plane
// strain keeps S_zz, MODEL.md sec. 6). Full tensors (the velocity gradient L^{ij} = dv^i/dx^j)
// are stored row-major: component i * Dim + j.
constexpr int component_count(Shape shape, int dim) {
  switch (shape) {
  case Shape::scalar:
    return 1;
  case Shape::vector:
    return dim;
  case Shape::symmetric_tensor:
    return dim == 3 ? 6 : 4;
  case Shape::tensor:
    return dim * dim;
  }
  return 0;
}

/// Component of entry (i, j) of a symmetric tensor in that storage.
constexpr int symmetric_index(int i, int j, int dim) {
  if (i == j)
    return i;
  if (dim == 2)
    return 2;
  return i + j == 1 ? 3 : (i + j == 3 ? 4 : 5);
}

template <Shape S, FieldKind K = FieldKind::real>
struct Field {
  static constexpr Shape shape = S;
  static constexpr FieldKind kind = K;
  static constexpr int components(int dim) { return component_count(S, dim); }
};

// clang-format off
struct Position         : Field<Shape::vector>           { static constexpr const char* name = "position"; };
struct Velocity         : Field<Shape::vector>           { static constexpr const char* name = "velocity"; };
struct Acceleration     : Field<Shape::vector>           { static constexpr const char* name = "acceleration"; };
struct Mass             : Field<Shape::scalar>           { static constexpr const char* name = "mass"; };
struct Density          : Field<Shape::scalar>           { static constexpr const char* name = "density"; };
struct DensityRate      : Field<Shape::scalar>           { static constexpr const char* name = "density_rate"; };
struct Pressure         : Field<Shape::scalar>           { static constexpr const char* name = "pressure"; };
struct ReferencePressure: Field<Shape::scalar>           { static constexpr const char* name = "reference_pressure"; };
struct Stress           : Field<Shape::symmetric_tensor> { static constexpr const char* name = "deviatoric_stress"; };
struct StressRate       : Field<Shape::symmetric_tensor> { static constexpr const char* name = "deviatoric_stress_rate"; };
struct ArtificialStress : Field<Shape::symmetric_tensor> { static constexpr const char* name = "artificial_stress"; };
struct VelocityGradient : Field<Shape::tensor>           { static constexpr const char* name = "velocity_gradient"; };
struct GradientCorrection : Field<Shape::tensor>         { static constexpr const char* name = "gradient_correction"; };
struct StressTerm       : Field<Shape::tensor>           { static constexpr const char* name = "stress_term"; };
// the total-Lagrangian solid (physics/total_lagrangian.hpp): X where the particle was made, F = dx/dX
struct ReferencePosition: Field<Shape::vector>           { static constexpr const char* name = "reference_position"; };
struct DeformationGradient : Field<Shape::tensor>        { static constexpr const char* name = "deformation_gradient"; };
struct MirrorVelocity   : Field<Shape::vector>           { static constexpr const char* name = "mirror_velocity"; };
// a solid particle as the fluid sees it, a moving wall (MODEL.md sec. 7): p_w and rho_w
struct InterfacePressure: Field<Shape::scalar>           { static constexpr const char* name = "interface_pressure"; };
struct InterfaceDensity : Field<Shape::scalar>           { static constexpr const char* name = "interface_density"; };
// the fluid's force on a solid particle per unit mass, kept apart when the solid is sub-cycled
struct InterfaceAcceleration : Field<Shape::vector>      { static constexpr const char* name = "interface_acceleration"; };
struct Nutrient         : Field<Shape::scalar>           { static constexpr const char* name = "nutrient"; };
struct NutrientRate     : Field<Shape::scalar>           { static constexpr const char* name = "nutrient_rate"; };
struct PhaseTag         : Field<Shape::scalar, FieldKind::u8>  { static constexpr const char* name = "phase"; };
struct Flags            : Field<Shape::scalar, FieldKind::u8>  { static constexpr const char* name = "flags"; };
struct Id               : Field<Shape::scalar, FieldKind::u64> { static constexpr const char* name = "id"; };
// clang-format on

} // namespace field

/// A list of field tags.
template <class... Tags>
struct FieldList {};

/// Every field a ParticleBuffer owns.
using AllFields =
    FieldList<field::Position, field::Velocity, field::Acceleration, field::Mass, field::Density,
              field::DensityRate, field::Pressure, field::ReferencePressure, field::Stress,
              field::StressRate, field::ArtificialStress, field::VelocityGradient,
              field::GradientCorrection, field::StressTerm, field::ReferencePosition,
              field::DeformationGradient, field::MirrorVelocity, field::InterfacePressure,
              field::InterfaceDensity, field::InterfaceAcceleration, field::Nutrient,
              field::NutrientRate, field::PhaseTag, field::Flags, field::Id>;

/// The C++ type that stores one component of field Tag when the simulation runs in Real.
template <class Tag, class RealT>
using value_t =
    std::conditional_t<Tag::kind == FieldKind::real, RealT,
                       std::conditional_t<Tag::kind == FieldKind::u8, std::uint8_t, std::uint64_t>>;

/// A field tag: has a name, a kind and a component count.
template <class T>
concept FieldTag = requires {
  { T::name } -> std::convertible_to<const char*>;
  { T::kind } -> std::convertible_to<FieldKind>;
  { T::components(3) } -> std::convertible_to<int>;
};

} // namespace biosph::kernels
