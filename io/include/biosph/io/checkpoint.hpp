#pragma once
// Checkpoints (docs/output.md): everything a run needs to continue bit for bit, in one HDF5
// file written through "<file>.tmp" and a rename. The file carries a format version and an
// FNV-1a checksum over every array and attribute, so a corrupted or truncated checkpoint is
// refused with a message, never half read.

#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace biosph::io {

/// A checkpoint that cannot be read or does not match the run; the message says why.
class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class ArrayType : std::uint8_t { f32, f64, u8, u64 };

struct CheckpointArray {
  std::string name;
  ArrayType type = ArrayType::f64;
  std::vector<std::uint8_t> bytes; ///< the values' raw bytes
  std::size_t element_size() const;
  std::size_t count() const { return bytes.size() / element_size(); }
};

/// The format this build writes. 2 (2026-12-18): the saved cell keys end in the particle's
/// slab along x (CellList::slab_bits), not in its sub-cell.
inline constexpr std::uint64_t checkpoint_format = 2;
/// The oldest format this build reads. A checkpoint older than checkpoint_format holds cell
/// keys of another layout: its particles are re-sorted on reading, so the run goes on equal
/// to round-off, not bit for bit.
inline constexpr std::uint64_t oldest_checkpoint_format = 1;

struct Checkpoint {
  std::uint64_t format = checkpoint_format; ///< the format it was read in (written: always
                                            ///< checkpoint_format)
  std::map<std::string, std::string> text;
  std::map<std::string, double> reals;
  std::map<std::string, std::uint64_t> counts;
  std::vector<CheckpointArray> arrays;

  /// The array `name`, or a CheckpointError naming it.
  const CheckpointArray& array(const std::string& name) const;
  bool has_array(const std::string& name) const;
  double real(const std::string& name) const;
  std::uint64_t count(const std::string& name) const;
  const std::string& string(const std::string& name) const;
};

/// Writes `c` to `path` atomically; OutputError (snapshot.hpp) on failure, with the path.
void write_checkpoint(const std::filesystem::path& path, const Checkpoint& c);
/// Reads and verifies a checkpoint; CheckpointError with the path and the reason on failure.
Checkpoint read_checkpoint(const std::filesystem::path& path);

} // namespace biosph::io
