#pragma once
// Runs a case file's simulation (biosph run) and estimates its cost (biosph check).

#include "biosph/io/case_file.hpp"

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <string>

namespace biosph::tools {

struct RunOptions {
  std::filesystem::path output; ///< output directory (the case's, or --out)
  int threads = 0;              ///< 0: all cores
  std::ostream* progress = nullptr;
  const std::atomic<bool>* interrupt = nullptr; ///< set by SIGINT: stop after the current step
  std::filesystem::path resume; ///< a checkpoint to continue from (empty: start at t = 0)
};

struct RunSummary {
  double simulated_time = 0;
  std::uint64_t steps = 0;
  std::size_t particles = 0;
  double wall_seconds = 0;
  std::size_t snapshots = 0;
  bool interrupted = false;
  std::filesystem::path xdmf, monitor, checkpoint;
};

/// What `biosph check` prints beyond the resolved parameters.
struct CaseEstimate {
  std::size_t fluid = 0, walls = 0, biofilm = 0;
  double sound_speed = 0; ///< c0 used [m/s]
  double dt = 0;          ///< first time step (Eq. 40 after the initial forces) [s]
  double steps = 0;
  unsigned solid_substeps = 1; ///< a sub-cycled solid's steps in each of the fluid's
  double memory_bytes = 0;     ///< the particles' fields
  int timed_steps = 0;         ///< steps of the case timed on this machine
  double seconds_per_step = 0; ///< their mean wall time
  double seconds = 0;          ///< steps times seconds_per_step
};

RunSummary run_case(const io::Case& c, const RunOptions& options);
/// Builds the case and times a few of its steps on this machine (threads 0: all cores).
CaseEstimate estimate_case(const io::Case& c, int threads = 0);

} // namespace biosph::tools
