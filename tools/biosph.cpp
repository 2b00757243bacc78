// The biosph command line: run, check, info (docs/cli.md). Exit codes:
//   0 success, 1 the run failed (numerics, output), 2 bad command line, case file or
//   checkpoint, 130 interrupted by SIGINT (the state and a checkpoint are written first).

#include "run_case.hpp"

#include "biosph/io/checkpoint.hpp"
#include "biosph/io/snapshot.hpp"
#include "biosph/kernels/operators.hpp"

#include <CLI/CLI.hpp>
#include <H5public.h>
#include <oneapi/tbb/version.h>
#include <signal.h>
#include <toml++/toml.h>
#include <xsimd/config/xsimd_config.hpp>

#include <Eigen/Core>

#include <atomic>
#include <fstream>
#include <iomanip>
#include <iostream>

namespace {

std::atomic<bool> interrupted{false};
extern "C" void on_sigint(int) {
  interrupted.store(true);
}

std::string human_bytes(double b) {
  const char* unit[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int k = 0;
  while (b >= 1024 && k < 4) {
    b /= 1024;
    ++k;
  }
  std::ostringstream o;
  o << std::setprecision(3) << b << " " << unit[k];
  return o.str();
}

int info() {
  std::cout << "biosph " << BIOSPH_VERSION << "\n"
            << "precision: double and float (case.precision)\n"
            << "dimensions: 2 and 3 (case.dimension)\n"
            << "SIMD instruction set: " << biosph::kernels::simd_arch_name() << "\n"
            << "dependencies: oneTBB " << TBB_VERSION_STRING << ", xsimd " << XSIMD_VERSION_MAJOR
            << "." << XSIMD_VERSION_MINOR << "." << XSIMD_VERSION_PATCH << ", HDF5 "
            << H5_VERS_MAJOR << "." << H5_VERS_MINOR << "." << H5_VERS_RELEASE << ", toml++ "
            << TOML_LIB_MAJOR << "." << TOML_LIB_MINOR << "." << TOML_LIB_PATCH << ", CLI11 "
            << CLI11_VERSION << ", Eigen " << EIGEN_WORLD_VERSION << "." << EIGEN_MAJOR_VERSION
            << "." << EIGEN_MINOR_VERSION << "\n";
  return 0;
}

int check(const std::string& file, const std::vector<std::string>& sets, int threads) {
  const auto c = biosph::io::load_case(file, sets);
  std::cout << "# " << file << ": valid\n# resolved parameters (defaults included)\n"
            << c.describe();
  for (const auto& n : c.notes)
    std::cout << "# note: " << n << "\n";
  std::cout << "# modules:";
  c.modules.for_each([&](const auto& m, bool on) {
    if (on)
      std::cout << " " << m.name;
  });
  std::cout << "\n" << std::flush;
  const auto e = biosph::tools::estimate_case(c, threads);
  const bool sub = c.params<biosph::physics::InterfaceModule>().sub_cycle &&
                   c.runs<biosph::physics::InterfaceModule>();
  std::cout << "# particles: " << e.fluid << " fluid, " << e.biofilm << " biofilm, " << e.walls
            << " wall, " << e.fluid + e.biofilm + e.walls << " in all\n"
            << "# largest wave speed of the step's rule"
            << (sub ? " (the solid is sub-cycled)" : "") << " = " << e.sound_speed << " m/s\n"
            << "# first time step " << e.dt << " s (Eq. 40), about " << e.steps
            << " steps to run.end_time";
  if (sub)
    std::cout << ", the solid taking " << e.solid_substeps << " steps in each";
  std::cout << "\n"
            << "# memory about " << human_bytes(e.memory_bytes) << " for the particles; cost "
            << "about " << std::setprecision(3) << e.seconds << " s here (" << e.timed_steps
            << " steps timed, " << e.seconds_per_step * 1e3
            << " ms each; the step can change as the flow develops)\n";
  return 0;
}

// Every key this build knows, as the Markdown tables of docs/case-file.md; with a file, rewrites
// that file's marked tables in place (the doc is generated from the parameter tables).
int keys(const std::string& doc_file) {
  if (doc_file.empty()) {
    for (const auto& [section, table] : biosph::io::key_tables())
      std::cout << "## " << section << "\n\n" << table << "\n";
    return 0;
  }
  std::ifstream in(doc_file);
  const std::string doc{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  std::string updated;
  try {
    updated = biosph::io::with_key_tables(doc);
  } catch (const std::invalid_argument& e) {
    std::cerr << "error: " << doc_file << ": " << e.what() << "\n";
    return 2;
  }
  if (updated == doc) {
    std::cout << doc_file << ": the key tables are current\n";
    return 0;
  }
  const std::string temporary = doc_file + ".tmp";
  std::ofstream(temporary) << updated;
  std::filesystem::rename(temporary, doc_file);
  std::cout << doc_file << ": key tables rewritten\n";
  return 0;
}

int run(const std::string& file, const std::vector<std::string>& sets, const std::string& out,
        int threads, const std::string& resume) {
  const auto c = biosph::io::load_case(file, sets);
  biosph::tools::RunOptions opt;
  opt.output = std::filesystem::path(out.empty() ? c.output.directory : out);
  opt.threads = threads;
  opt.resume = resume;
  opt.progress = &std::cerr;
  opt.interrupt = &interrupted;
  signal(SIGINT, on_sigint);
  std::cerr << "biosph run " << file << " -> " << opt.output.string() << "\n";
  const auto r = biosph::tools::run_case(c, opt);
  std::cout << (r.interrupted ? "interrupted" : "finished") << ": t = " << r.simulated_time
            << " s in " << r.steps << " steps, " << r.particles << " particles, "
            << std::setprecision(3) << r.wall_seconds << " s wall, "
            << (r.wall_seconds > 0 ? double(r.particles) * double(r.steps) / r.wall_seconds : 0)
            << " particle-steps/s\n"
            << "wrote " << r.snapshots << " snapshots (" << r.xdmf.string() << "), "
            << r.monitor.string() << " and the checkpoint " << r.checkpoint.string() << "\n";
  return r.interrupted ? 130 : 0;
}

} // namespace

int main(int argc, char** argv) {
  CLI::App app{"biosph: SPH simulation of biofilms in flow (docs/cli.md)"};
  app.require_subcommand(1);
  std::string file, out, resume;
  std::vector<std::string> sets;
  int threads = 0;

  auto* run_cmd = app.add_subcommand("run", "run a case file");
  run_cmd->add_option("case", file, "the case file (TOML)")->required()->check(CLI::ExistingFile);
  run_cmd->add_option("--set", sets, "override a case value, key=value (repeatable)");
  run_cmd->add_option("--out", out, "output directory (default: the case's output.directory)");
  run_cmd->add_option("--threads", threads, "worker threads (default: all cores)")
      ->check(CLI::Range(1, 1024));
  run_cmd
      ->add_option("--resume", resume,
                   "continue from a checkpoint of this case (bit for bit; run.end_time, "
                   "run.max_steps and output.* may differ)")
      ->check(CLI::ExistingFile);

  auto* check_cmd = app.add_subcommand("check", "validate a case file and time a few of its steps");
  check_cmd->add_option("case", file, "the case file (TOML)")->required()->check(CLI::ExistingFile);
  check_cmd->add_option("--set", sets, "override a case value, key=value (repeatable)");
  check_cmd->add_option("--threads", threads, "worker threads for the timed steps")
      ->check(CLI::Range(1, 1024));

  std::string doc_file;
  auto* keys_cmd = app.add_subcommand(
      "keys", "every case key with its type, default and meaning (docs/case-file.md's tables)");
  keys_cmd
      ->add_option("--doc", doc_file,
                   "rewrite the tables between this file's '<!-- keys: section -->' markers")
      ->check(CLI::ExistingFile);

  app.add_subcommand("info", "version, precision, SIMD instruction set, dependency versions");
  app.footer("Exit codes: 0 success, 1 the run failed, 2 bad command line, case file or "
             "checkpoint, 130 interrupted (SIGINT; the state and a checkpoint are written).");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    if (run_cmd->parsed())
      return run(file, sets, out, threads, resume);
    if (check_cmd->parsed())
      return check(file, sets, threads);
    if (keys_cmd->parsed())
      return keys(doc_file);
    return info();
  } catch (const biosph::io::CaseError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const biosph::io::CheckpointError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
