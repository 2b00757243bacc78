#pragma once
// A particle buffer in the files a run writes: the fields of a snapshot, and a checkpoint of
// every field the buffer holds with the run's own state (docs/output.md).

#include "biosph/io/checkpoint.hpp"
#include "biosph/io/snapshot.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/physics/hydrostatic_field.hpp"

#include <cstring>
#include <map>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

namespace biosph::io {

/// The snapshot fields `names` of buf (the position always first), each as its buffer field,
/// but for the pressure, which gets back what the hydrostatic split took off (`reference`).
/// A name the buffer does not hold is skipped.
template <kernels::Real T, int Dim>
std::vector<SnapshotField> snapshot_fields(const kernels::ParticleBuffer<T, Dim>& buf,
                                           const std::vector<std::string>& names,
                                           const physics::PressureReference<Dim>& reference) {
  namespace f = kernels::field;
  const std::size_t n = buf.size();
  std::vector<std::string> wanted{"position"};
  for (const auto& name : names)
    if (name != "position")
      wanted.push_back(name);
  std::vector<SnapshotField> out;
  const auto fields = buf.fields();
  for (const auto& name : wanted) {
    const auto it = std::find_if(fields.begin(), fields.end(),
                                 [&](const kernels::FieldInfo& i) { return name == i.name; });
    if (it == fields.end())
      continue;
    const auto& info = *it;
    const bool vector = info.shape == f::Shape::vector;
    const int comps = vector ? 3 : info.components; // ParaView wants 3D vectors
    SnapshotField s{info.name,
                    info.units,
                    comps,
                    {},
                    {},
                    {},
                    vector ? "Vector" : comps == 1 ? "Scalar" : "Matrix"};
    if (info.kind == kernels::FieldKind::u8) {
      const auto b = buf.bytes(info.key, 0);
      s.bytes.assign(reinterpret_cast<const std::uint8_t*>(b.data()),
                     reinterpret_cast<const std::uint8_t*>(b.data()) + n);
    } else if (info.kind == kernels::FieldKind::u64) {
      const auto b = buf.bytes(info.key, 0);
      const auto* v = reinterpret_cast<const std::uint64_t*>(b.data());
      s.integers.assign(v, v + n);
    } else {
      s.data.assign(std::size_t(comps) * n, 0.0);
      for (int c = 0; c < info.components; ++c) {
        const auto* v = reinterpret_cast<const T*>(buf.bytes(info.key, c).data());
        for (std::size_t i = 0; i < n; ++i)
          s.data[std::size_t(comps) * i + std::size_t(c)] = double(v[i]);
      }
    }
    if (name == "pressure")
      for (std::size_t i = 0; i < n; ++i) {
        std::array<double, Dim> x;
        for (int a = 0; a < Dim; ++a)
          x[a] = double(buf.template span<f::Position>(a)[i]);
        s.data[i] += reference.at(x);
      }
    out.push_back(std::move(s));
  }
  return out;
}

/// Every field the buffer holds, raw, as "<field>.<component>" arrays of a checkpoint.
template <kernels::Real T, int Dim>
void pack_particles(const kernels::ParticleBuffer<T, Dim>& buf, Checkpoint& k) {
  for (const auto& f : buf.fields())
    for (int c = 0; c < f.components; ++c) {
      const auto bytes = buf.bytes(f.key, c);
      CheckpointArray a{std::string(f.name) + "." + std::to_string(c),
                        f.kind == kernels::FieldKind::u8    ? ArrayType::u8
                        : f.kind == kernels::FieldKind::u64 ? ArrayType::u64
                        : std::is_same_v<T, float>          ? ArrayType::f32
                                                            : ArrayType::f64,
                        {}};
      a.bytes.resize(bytes.size());
      std::memcpy(a.bytes.data(), bytes.data(), bytes.size());
      k.arrays.push_back(std::move(a));
    }
}

/// Restores every field the buffer holds from a checkpoint of as many particles. A field the
/// checkpoint lacks that its writer kept at zero (`zero_if_missing`, by name: a field added to
/// the model after the checkpoint was written) goes on as zeros; any other missing or
/// mismatched array is a CheckpointError naming it.
template <kernels::Real T, int Dim>
void unpack_particles(const Checkpoint& k, kernels::ParticleBuffer<T, Dim>& buf,
                      const std::vector<std::string>& zero_if_missing = {}) {
  for (const auto& f : buf.fields())
    for (int c = 0; c < f.components; ++c) {
      const std::string name = std::string(f.name) + "." + std::to_string(c);
      const auto out = buf.bytes(f.key, c);
      if (!k.has_array(name) && std::find(zero_if_missing.begin(), zero_if_missing.end(),
                                          std::string(f.name)) != zero_if_missing.end()) {
        std::fill(out.begin(), out.end(), std::byte{0});
        continue;
      }
      const auto& a = k.array(name);
      if (a.bytes.size() != out.size())
        throw CheckpointError("checkpoint array " + name + " does not match this run (" +
                              std::to_string(a.count()) + " values for " +
                              std::to_string(buf.size()) + " particles)");
      std::memcpy(out.data(), a.bytes.data(), out.size());
    }
}

} // namespace biosph::io
