#pragma once
// Field tags that only the tests declare: the kernels hold any field a caller defines, so the
// kernel tests need none of physics' fields (physics/fields.hpp).

#include "biosph/kernels/fields.hpp"

namespace biosph::test_field {
using kernels::field::Field;
using kernels::field::Position;
using kernels::field::Shape;
// clang-format off
struct Tensor     : Field<Shape::symmetric_tensor> { static constexpr const char* name = "test_tensor"; static constexpr const char* units = "1"; };
struct Scalar     : Field<Shape::scalar>           { static constexpr const char* name = "test_scalar"; static constexpr const char* units = "1"; };
struct ScalarRate : Field<Shape::scalar>           { static constexpr const char* name = "test_scalar_rate"; static constexpr const char* units = "1/s"; };
struct Copied     : Field<Shape::vector>           { static constexpr const char* name = "test_copied"; static constexpr const char* units = "m"; using initial_copy_of = Position; };
struct Identity   : Field<Shape::tensor>           { static constexpr const char* name = "test_identity"; static constexpr const char* units = "1"; static constexpr bool initial_identity = true; };
// clang-format on
} // namespace biosph::test_field
