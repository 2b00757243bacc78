// Checkpoint files through the HDF5 C API: /checkpoint with attributes (text, reals, counts,
// format, checksum) and one dataset per array under /checkpoint/arrays.

#include "biosph/io/checkpoint.hpp"

#include "biosph/io/snapshot.hpp"

#include "hdf5_handle.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cstring>
#include <system_error>

namespace biosph::io {

namespace {

using detail::Handle;

hid_t file_type(ArrayType t) {
  switch (t) {
  case ArrayType::f32:
    return H5T_IEEE_F32LE;
  case ArrayType::f64:
    return H5T_IEEE_F64LE;
  case ArrayType::u8:
    return H5T_STD_U8LE;
  case ArrayType::u64:
    return H5T_STD_U64LE;
  }
  return H5T_STD_U8LE;
}
hid_t memory_type(ArrayType t) {
  switch (t) {
  case ArrayType::f32:
    return H5T_NATIVE_FLOAT;
  case ArrayType::f64:
    return H5T_NATIVE_DOUBLE;
  case ArrayType::u8:
    return H5T_NATIVE_UINT8;
  case ArrayType::u64:
    return H5T_NATIVE_UINT64;
  }
  return H5T_NATIVE_UINT8;
}

/// FNV-1a over everything the checkpoint holds, in a fixed order.
std::uint64_t checksum(const Checkpoint& c) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= b[i];
      h *= 1099511628211ull;
    }
  };
  for (const auto& [k, v] : c.text) {
    mix(k.data(), k.size());
    mix(v.data(), v.size());
  }
  for (const auto& [k, v] : c.reals) {
    mix(k.data(), k.size());
    mix(&v, sizeof v);
  }
  for (const auto& [k, v] : c.counts) {
    mix(k.data(), k.size());
    mix(&v, sizeof v);
  }
  std::vector<const CheckpointArray*> order; // name order, whatever order they are held in
  for (const auto& a : c.arrays)
    order.push_back(&a);
  std::sort(order.begin(), order.end(), [](auto* x, auto* y) { return x->name < y->name; });
  for (const auto* a : order) {
    mix(a->name.data(), a->name.size());
    const auto t = std::uint8_t(a->type);
    mix(&t, 1);
    mix(a->bytes.data(), a->bytes.size());
  }
  return h;
}

void fail_write(const std::filesystem::path& p, const std::string& what) {
  throw OutputError(p.string() + ": cannot " + what + " (is the disk full?)");
}

template <class V>
void attribute(hid_t obj, const std::string& name, hid_t type, const V& v,
               const std::filesystem::path& p) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle a(H5Acreate2(obj, name.c_str(), type, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (a.id < 0 || H5Awrite(a.id, type, &v) < 0)
    fail_write(p, "write attribute " + name);
}
void text_attribute(hid_t obj, const std::string& name, const std::string& v,
                    const std::filesystem::path& p) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.id, std::max<std::size_t>(v.size(), 1));
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle a(H5Acreate2(obj, name.c_str(), type.id, space.id, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (a.id < 0 || H5Awrite(a.id, type.id, v.c_str()) < 0)
    fail_write(p, "write attribute " + name);
}

} // namespace

std::size_t CheckpointArray::element_size() const {
  switch (type) {
  case ArrayType::f32:
    return 4;
  case ArrayType::f64:
  case ArrayType::u64:
    return 8;
  case ArrayType::u8:
    return 1;
  }
  return 1;
}

const CheckpointArray& Checkpoint::array(const std::string& name) const {
  for (const auto& a : arrays)
    if (a.name == name)
      return a;
  throw CheckpointError("checkpoint has no array '" + name + "'");
}
bool Checkpoint::has_array(const std::string& name) const {
  return std::any_of(arrays.begin(), arrays.end(), [&](const auto& a) { return a.name == name; });
}
double Checkpoint::real(const std::string& name) const {
  const auto it = reals.find(name);
  if (it == reals.end())
    throw CheckpointError("checkpoint has no value '" + name + "'");
  return it->second;
}
std::uint64_t Checkpoint::count(const std::string& name) const {
  const auto it = counts.find(name);
  if (it == counts.end())
    throw CheckpointError("checkpoint has no count '" + name + "'");
  return it->second;
}
const std::string& Checkpoint::string(const std::string& name) const {
  const auto it = text.find(name);
  if (it == text.end())
    throw CheckpointError("checkpoint has no text '" + name + "'");
  return it->second;
}

void write_checkpoint(const std::filesystem::path& path, const Checkpoint& c) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const auto tmp = std::filesystem::path(path.string() + ".tmp");
  {
    Handle f(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    if (f.id < 0)
      fail_write(tmp, "create the checkpoint");
    Handle g(H5Gcreate2(f.id, "/checkpoint", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    Handle arrays(H5Gcreate2(f.id, "/checkpoint/arrays", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                  H5Gclose);
    if (g.id < 0 || arrays.id < 0)
      fail_write(tmp, "create the checkpoint groups");
    attribute(g.id, "format_version", H5T_NATIVE_UINT64, checkpoint_format, tmp);
    attribute(g.id, "checksum", H5T_NATIVE_UINT64, checksum(c), tmp);
    for (const auto& [k, v] : c.text)
      text_attribute(g.id, "text:" + k, v, tmp);
    for (const auto& [k, v] : c.reals)
      attribute(g.id, "real:" + k, H5T_NATIVE_DOUBLE, v, tmp);
    for (const auto& [k, v] : c.counts)
      attribute(g.id, "count:" + k, H5T_NATIVE_UINT64, v, tmp);
    for (const auto& a : c.arrays) {
      const hsize_t n = a.count();
      Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose);
      Handle d(H5Dcreate2(arrays.id, a.name.c_str(), file_type(a.type), space.id, H5P_DEFAULT,
                          H5P_DEFAULT, H5P_DEFAULT),
               H5Dclose);
      if (d.id < 0 || (n > 0 && H5Dwrite(d.id, memory_type(a.type), H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                         a.bytes.data()) < 0))
        fail_write(tmp, "write array " + a.name);
      attribute(d.id, "type", H5T_NATIVE_UINT8, std::uint8_t(a.type), tmp);
    }
    if (H5Fflush(f.id, H5F_SCOPE_GLOBAL) < 0)
      fail_write(tmp, "flush the checkpoint");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec)
    throw OutputError(path.string() +
                      ": cannot rename the finished checkpoint into place: " + ec.message());
}

Checkpoint read_checkpoint(const std::filesystem::path& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  auto bad = [&](const std::string& why) -> CheckpointError {
    return CheckpointError(path.string() + ": not a usable checkpoint: " + why);
  };
  if (!std::filesystem::exists(path))
    throw bad("no such file");
  Handle f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (f.id < 0)
    throw bad("HDF5 cannot open it (truncated or corrupted?)");
  Handle g(H5Gopen2(f.id, "/checkpoint", H5P_DEFAULT), H5Gclose);
  if (g.id < 0)
    throw bad("no /checkpoint group (is it a snapshot?)");
  Checkpoint c;
  std::uint64_t version = 0, stored_sum = 0;
  bool have_version = false, have_sum = false;
  // attributes
  const int n_attr = H5Aget_num_attrs(g.id);
  for (int i = 0; i < n_attr; ++i) {
    Handle a(
        H5Aopen_by_idx(g.id, ".", H5_INDEX_NAME, H5_ITER_INC, hsize_t(i), H5P_DEFAULT, H5P_DEFAULT),
        H5Aclose);
    if (a.id < 0)
      throw bad("an attribute cannot be read");
    char name_buf[512];
    if (H5Aget_name(a.id, sizeof name_buf, name_buf) < 0)
      throw bad("an attribute name cannot be read");
    const std::string name(name_buf);
    Handle type(H5Aget_type(a.id), H5Tclose);
    herr_t ok = 0;
    if (name == "format_version") {
      ok = H5Aread(a.id, H5T_NATIVE_UINT64, &version);
      have_version = true;
    } else if (name == "checksum") {
      ok = H5Aread(a.id, H5T_NATIVE_UINT64, &stored_sum);
      have_sum = true;
    } else if (name.rfind("text:", 0) == 0) {
      std::string v(H5Tget_size(type.id), '\0');
      Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
      H5Tset_size(mem.id, v.size());
      ok = H5Aread(a.id, mem.id, v.data());
      v.resize(std::strlen(v.c_str()));
      c.text[name.substr(5)] = v;
    } else if (name.rfind("real:", 0) == 0) {
      double v = 0;
      ok = H5Aread(a.id, H5T_NATIVE_DOUBLE, &v);
      c.reals[name.substr(5)] = v;
    } else if (name.rfind("count:", 0) == 0) {
      std::uint64_t v = 0;
      ok = H5Aread(a.id, H5T_NATIVE_UINT64, &v);
      c.counts[name.substr(6)] = v;
    }
    if (ok < 0)
      throw bad("attribute " + name + " cannot be read");
  }
  if (!have_version || !have_sum)
    throw bad("no format version or checksum");
  if (version < oldest_checkpoint_format || version > checkpoint_format)
    throw bad("format version " + std::to_string(version) + ", this build reads " +
              std::to_string(oldest_checkpoint_format) + " to " +
              std::to_string(checkpoint_format));
  c.format = version;
  // arrays, in name order (HDF5's index), as they were written in name order
  Handle arrays(H5Gopen2(g.id, "arrays", H5P_DEFAULT), H5Gclose);
  if (arrays.id < 0)
    throw bad("no arrays group");
  hsize_t n_obj = 0;
  H5Gget_num_objs(arrays.id, &n_obj);
  for (hsize_t i = 0; i < n_obj; ++i) {
    char name_buf[512];
    if (H5Gget_objname_by_idx(arrays.id, i, name_buf, sizeof name_buf) < 0)
      throw bad("an array name cannot be read");
    Handle d(H5Dopen2(arrays.id, name_buf, H5P_DEFAULT), H5Dclose);
    if (d.id < 0)
      throw bad(std::string("array ") + name_buf + " cannot be opened");
    std::uint8_t type = 0;
    Handle at(H5Aopen(d.id, "type", H5P_DEFAULT), H5Aclose);
    if (at.id < 0 || H5Aread(at.id, H5T_NATIVE_UINT8, &type) < 0 || type > 3)
      throw bad(std::string("array ") + name_buf + " has no valid type");
    CheckpointArray arr;
    arr.name = name_buf;
    arr.type = ArrayType(type);
    Handle space(H5Dget_space(d.id), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.id);
    if (n < 0)
      throw bad(std::string("array ") + name_buf + " has no size");
    arr.bytes.resize(std::size_t(n) * arr.element_size());
    if (n > 0 &&
        H5Dread(d.id, memory_type(arr.type), H5S_ALL, H5S_ALL, H5P_DEFAULT, arr.bytes.data()) < 0)
      throw bad(std::string("array ") + name_buf + " cannot be read (truncated?)");
    c.arrays.push_back(std::move(arr));
  }
  if (checksum(c) != stored_sum)
    throw bad("checksum mismatch (the file was changed or damaged after it was written)");
  return c;
}

} // namespace biosph::io
