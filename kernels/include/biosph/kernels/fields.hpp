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

// The fields every particle model has: the kernels' own operators and the integrator use them.
// A physics module declares the fields it adds in its own header, the same way; a buffer holds
// a field once a stage or the model asks for it (ParticleBuffer::add).
// clang-format off
struct Position         : Field<Shape::vector>           { static constexpr const char* name = "position"; static constexpr const char* units = "m"; };
struct Velocity         : Field<Shape::vector>           { static constexpr const char* name = "velocity"; static constexpr const char* units = "m/s"; };
struct Acceleration     : Field<Shape::vector>           { static constexpr const char* name = "acceleration"; static constexpr const char* units = "m/s^2"; };
struct Mass             : Field<Shape::scalar>           { static constexpr const char* name = "mass"; static constexpr const char* units = "kg (per m of depth in 2D)"; };
struct Density          : Field<Shape::scalar>           { static constexpr const char* name = "density"; static constexpr const char* units = "kg/m^3"; };
struct DensityRate      : Field<Shape::scalar>           { static constexpr const char* name = "density_rate"; static constexpr const char* units = "kg/m^3/s"; };
struct Pressure         : Field<Shape::scalar>           { static constexpr const char* name = "pressure"; static constexpr const char* units = "Pa"; };
// L^{ij} = dv^i/dx^j, the velocity-gradient operator's output (operators.hpp)
struct VelocityGradient : Field<Shape::tensor>           { static constexpr const char* name = "velocity_gradient"; static constexpr const char* units = "1/s"; };
struct PhaseTag         : Field<Shape::scalar, FieldKind::u8>  { static constexpr const char* name = "phase"; static constexpr const char* units = "0 fluid, 1 biofilm, 2 wall, 3 detached"; };
struct Flags            : Field<Shape::scalar, FieldKind::u8>  { static constexpr const char* name = "flags"; static constexpr const char* units = "bits (kernels::flag)"; };
struct Id               : Field<Shape::scalar, FieldKind::u64> { static constexpr const char* name = "id"; static constexpr const char* units = "1"; };
// clang-format on

} // namespace field

/// A list of field tags.
template <class... Tags>
struct FieldList {};

/// The fields every ParticleBuffer holds from the start.
using CoreFields =
    FieldList<field::Position, field::Velocity, field::Acceleration, field::Mass, field::Density,
              field::DensityRate, field::Pressure, field::PhaseTag, field::Flags, field::Id>;

/// The C++ type that stores one component of field Tag when the simulation runs in Real.
template <class Tag, class RealT>
using value_t =
    std::conditional_t<Tag::kind == FieldKind::real, RealT,
                       std::conditional_t<Tag::kind == FieldKind::u8, std::uint8_t, std::uint64_t>>;

/// A field tag: has a name, a kind and a component count.
template <class T>
concept FieldTag = requires {
  { T::name } -> std::convertible_to<const char*>;
  { T::units } -> std::convertible_to<const char*>;
  { T::kind } -> std::convertible_to<FieldKind>;
  { T::components(3) } -> std::convertible_to<int>;
};

/// A field's identity at run time: the address of its tag's name (an inline variable, so one
/// address in the whole program), compared by pointer where a hot path looks a field up.
using FieldKey = const void*;
template <FieldTag Tag>
FieldKey field_key() {
  return &Tag::name;
}

/// What a buffer knows of a field without its tag: for checkpoints, snapshots and messages.
struct FieldInfo {
  FieldKey key = nullptr;
  const char* name = "";
  const char* units = "";
  FieldKind kind = FieldKind::real;
  field::Shape shape = field::Shape::scalar;
  int components = 1;
};

/// How a field starts when a buffer adds it or gets new particles (ParticleSet::write): zero,
/// unless its tag says `using initial_copy_of = OtherTag;` (a copy of that field, e.g. a
/// reference position) or `static constexpr bool initial_identity = true;` (a tensor field
/// that starts as the identity, e.g. a deformation gradient).
template <class Tag>
concept CopiedAtStart = requires {
  typename Tag::initial_copy_of;
};
template <class Tag>
concept IdentityAtStart = requires {
  requires Tag::initial_identity;
};

} // namespace biosph::kernels
