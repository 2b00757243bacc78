#pragma once
// A pipeline of stages run as a oneTBB flow graph (DESIGN.md "Stages and the graph").
//
// Edges come from the stages' declared views, in the order the stages were added: stage j
// depends on an earlier stage i if j reads what i writes (read after write), writes what i
// reads (write after read) or writes what i writes (write after write). Two writers of a field
// are therefore always ordered, by insertion. Redundant edges (implied through another stage)
// are dropped, so stages with no path between them run concurrently. Inside a node the stage
// runs over blocks of Morton-contiguous cells with tbb::parallel_for, unless it asks to be
// called once (Granularity::whole). Per-particle stages (Granularity::particles) added one
// right after another share one node, a task: each block runs through all of them in turn,
// which is the same as running them one after the other, since none reads another block's
// particles, and saves the graph a node and a parallel loop for each (the example 3.1 step
// runs 15 nodes for its 23 stages, 1-2 % faster; docs/fsi.md, "Throughput").
// The graph is built on the first run and reused.

#include "biosph/graph/parallel.hpp"
#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/operators.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/physics/stage.hpp"

#include <oneapi/tbb/flow_graph.h>
#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace biosph::graph {

/// An exception thrown inside a stage, re-thrown to the caller of Pipeline::run with the
/// stage's name in front of the original message.
class StageError : public std::runtime_error {
 public:
  StageError(std::string stage, const std::string& message)
      : std::runtime_error("stage '" + stage + "': " + message)
      , stage_(std::move(stage)) {}
  const std::string& stage() const { return stage_; }

 private:
  std::string stage_;
};

namespace detail {
/// A field a stage reads or writes: its key (compared) and its name (printed).
struct FieldUse {
  kernels::FieldKey key;
  const char* name;
  bool operator==(const FieldUse& o) const { return key == o.key; }
};
template <class ViewT>
struct view_access;
template <class T, int D, class... A>
struct view_access<kernels::View<T, D, A...>> {
  static void collect(std::vector<FieldUse>& reads, std::vector<FieldUse>& writes) {
    (add<A>(reads, writes), ...);
  }
  template <class Acc>
  static void add(std::vector<FieldUse>& reads, std::vector<FieldUse>& writes) {
    using Tag = typename Acc::tag;
    (Acc::writable ? writes : reads).push_back({kernels::field_key<Tag>(), Tag::name});
  }
};
} // namespace detail

/// A directed edge between stages (by index in insertion order): `from` runs before `to`.
struct StageEdge {
  std::size_t from, to;
  bool operator==(const StageEdge&) const = default;
};

template <kernels::Real T, int Dim>
class Pipeline {
 public:
  using Buffer = kernels::ParticleBuffer<T, Dim>;
  using Cells = kernels::CellList<T, Dim>;

  /// Stages run on `particles` with neighbours from `cells` (rebuilt by the caller between
  /// runs as needed). With an arena, the graph is built and run inside it.
  Pipeline(Buffer& particles, const Cells& cells, std::size_t cell_grain = default_cell_grain,
           tbb::task_arena* arena = nullptr)
      : particles_(&particles)
      , cells_(&cells)
      , grain_(cell_grain)
      , arena_(arena) {}
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Appends a stage; returns its index. Not allowed once the pipeline has run.
  template <class S>
  std::size_t add(S stage) {
    static_assert(physics::check_stage<S>());
    static_assert(std::is_same_v<typename S::view_type::real_type, T> && S::view_type::dim == Dim,
                  "the stage's Real or Dim differs from the pipeline's");
    if (graph_)
      throw std::logic_error("Pipeline::add: stage '" + std::string(S::name) +
                             "' added after the first run (the graph is built once)");
    Node node;
    node.name = S::name;
    detail::view_access<typename S::view_type>::collect(node.reads, node.writes);
    constexpr auto granularity = physics::granularity_of<S>();
    node.granularity = granularity;
    // The view is taken when the stage is added (which adds the fields it declares to the
    // buffer) and again once per run, before the blocks: taking it per block cost a look-up of
    // each field per block.
    using ViewT = typename S::view_type;
    auto view = std::make_shared<ViewT>(physics::make_view<ViewT>(*particles_));
    node.prepare = [this, view] {
      *view = physics::make_view<ViewT>(*particles_);
      cells_->check(view->generation());
    };
    node.body = [this, view, stage = std::move(stage)](const physics::StepInfo& info,
                                                       kernels::CellBlock block) {
      stage(*view, *cells_, block, info);
    };
    nodes_.push_back(std::move(node));
    derive_edges();
    const std::size_t index = nodes_.size() - 1;
    constexpr auto per_particle = physics::Granularity::particles;
    const bool fuse = granularity == per_particle && !tasks_.empty() &&
                      nodes_[tasks_.back().stages.back()].granularity == per_particle;
    if (fuse) {
      tasks_.back().stages.push_back(index);
      tasks_.back().name += "+" + nodes_[index].name;
    } else {
      tasks_.push_back({{index}, nodes_[index].name, 0});
    }
    return index;
  }

  /// Runs every stage once, respecting the derived order. An exception in a stage reaches the
  /// caller as StageError; the pipeline can be run again afterwards.
  void run(const physics::StepInfo& info) {
    auto go = [&] {
      if (!graph_)
        build_graph();
      info_ = info;
      start_->try_put(tbb::flow::continue_msg());
      try {
        graph_->wait_for_all();
      } catch (...) {
        graph_->reset(); // a cancelled graph must be reset before it runs again
        throw;
      }
    };
    if (arena_)
      arena_->execute(go);
    else
      go();
  }

  /// Runs the stages over these blocks only, rather than over every cell (the cells that hold
  /// a sub-cycled solid: VelocityVerlet). The list is read at each run; nullptr: every cell.
  void restrict_to(const std::vector<kernels::CellBlock>* blocks) { blocks_ = blocks; }

  std::size_t size() const { return nodes_.size(); }
  const std::string& stage_name(std::size_t i) const { return nodes_.at(i).name; }
  /// The edges that remain after redundant ones are dropped, sorted by (from, to).
  const std::vector<StageEdge>& edges() const { return edges_; }
  /// Whether stage i runs before stage j (a path of edges from i to j).
  bool ordered(std::size_t i, std::size_t j) const {
    return j < ancestors_.size() && i < ancestors_[j].size() && ancestors_[j][i];
  }

  /// The tasks the graph runs, in insertion order: each a list of stage indices, one stage or
  /// per-particle stages that follow one another (run block by block as one node).
  std::vector<std::vector<std::size_t>> tasks() const {
    std::vector<std::vector<std::size_t>> t;
    for (const auto& task : tasks_)
      t.push_back(task.stages);
    return t;
  }

  /// Wall time spent in each task since construction or reset_times(), in insertion order
  /// (tasks that ran concurrently both count their own time). A task of several stages is
  /// named by its stages joined with '+'.
  std::vector<std::pair<std::string, double>> stage_times() const {
    std::vector<std::pair<std::string, double>> t;
    for (const auto& task : tasks_)
      t.emplace_back(task.name, task.seconds);
    return t;
  }
  void reset_times() {
    for (auto& task : tasks_)
      task.seconds = 0;
  }

  /// The graph in Graphviz dot: one box per stage with its reads and writes.
  std::string dot() const {
    std::ostringstream out;
    out << "digraph pipeline {\n  node [shape=box, fontname=monospace];\n";
    for (std::size_t i = 0; i < nodes_.size(); ++i)
      out << "  s" << i << " [label=\"" << nodes_[i].name << "\\nreads: " << names(nodes_[i].reads)
          << "\\nwrites: " << names(nodes_[i].writes) << "\"];\n";
    for (const auto& e : edges_)
      out << "  s" << e.from << " -> s" << e.to << ";\n";
    out << "}\n";
    return out.str();
  }

  /// Plain-text summary: stages by wave (a wave's stages may run concurrently).
  std::string describe() const {
    std::vector<std::size_t> wave(nodes_.size(), 0);
    std::size_t waves = 0;
    for (std::size_t j = 0; j < nodes_.size(); ++j) {
      for (const auto& e : edges_)
        if (e.to == j)
          wave[j] = std::max(wave[j], wave[e.from] + 1);
      waves = std::max(waves, wave[j] + 1);
    }
    std::ostringstream out;
    for (std::size_t w = 0; w < waves; ++w) {
      out << "wave " << w << ":";
      for (std::size_t j = 0; j < nodes_.size(); ++j)
        if (wave[j] == w)
          out << " " << nodes_[j].name;
      out << "\n";
    }
    return out.str();
  }

 private:
  struct Node {
    std::string name;
    std::vector<detail::FieldUse> reads, writes;
    physics::Granularity granularity = physics::Granularity::cell_blocks;
    std::function<void()> prepare; // takes the stage's view of the buffer as it is now
    std::function<void(const physics::StepInfo&, kernels::CellBlock)> body;
  };
  struct Task {
    std::vector<std::size_t> stages; // consecutive stage indices
    std::string name;
    double seconds = 0; // wall time spent in the task, over all runs
  };

  // Runs stage i on one block (or, without a block, takes its view); an exception leaves with
  // the stage's name.
  void run_stage(std::size_t i, const kernels::CellBlock* block) const {
    try {
      if (block)
        nodes_[i].body(info_, *block);
      else
        nodes_[i].prepare();
    } catch (const StageError&) {
      throw;
    } catch (const std::exception& e) {
      throw StageError(nodes_[i].name, e.what());
    } catch (...) {
      throw StageError(nodes_[i].name, "unknown exception");
    }
  }
  void run_task(const Task& task) const {
    for (std::size_t i : task.stages)
      run_stage(i, nullptr);
    if (nodes_[task.stages[0]].granularity == physics::Granularity::whole) { // a task alone
      const auto all = kernels::all_cells(*cells_);
      run_stage(task.stages[0], &all);
      return;
    }
    auto run_block = [&](kernels::CellBlock block) {
      for (std::size_t i : task.stages)
        run_stage(i, &block);
    };
    if (blocks_)
      tbb::parallel_for(std::size_t(0), blocks_->size(),
                        [&](std::size_t k) { run_block((*blocks_)[k]); });
    else
      for_each_cell_block(cells_->cell_count(), run_block, grain_);
  }

  static bool edge_order(const StageEdge& x, const StageEdge& y) {
    return x.from != y.from ? x.from < y.from : x.to < y.to;
  }
  static bool intersect(const std::vector<detail::FieldUse>& a,
                        const std::vector<detail::FieldUse>& b) {
    for (const auto& x : a)
      for (const auto& y : b)
        if (x == y)
          return true;
    return false;
  }
  static std::string names(const std::vector<detail::FieldUse>& fields) {
    std::string s;
    for (const auto& f : fields)
      s += (s.empty() ? "" : ", ") + std::string(f.name);
    return s.empty() ? "-" : s;
  }

  // Conflicts of the newest stage j with every earlier one, then transitive reduction: visiting
  // earlier stages from the latest down, a conflict already implied through a later ancestor
  // needs no edge of its own.
  void derive_edges() {
    const std::size_t j = nodes_.size() - 1;
    const Node& b = nodes_[j];
    std::vector<bool> reach(nodes_.size(), false);
    for (std::size_t i = j; i-- > 0;) {
      const Node& a = nodes_[i];
      const bool conflict = intersect(a.writes, b.reads) || intersect(a.reads, b.writes) ||
                            intersect(a.writes, b.writes);
      if (!conflict || reach[i])
        continue;
      edges_.push_back({i, j});
      reach[i] = true;
      for (std::size_t k = 0; k < i; ++k)
        if (ancestors_[i][k])
          reach[k] = true;
    }
    ancestors_.push_back(reach);
    std::sort(edges_.begin(), edges_.end(), edge_order);
  }

  void build_graph() {
    graph_ = std::make_unique<tbb::flow::graph>();
    start_ = std::make_unique<tbb::flow::broadcast_node<tbb::flow::continue_msg>>(*graph_);
    flow_.clear();
    std::vector<std::size_t> task_of(nodes_.size());
    for (std::size_t t = 0; t < tasks_.size(); ++t) {
      for (std::size_t i : tasks_[t].stages)
        task_of[i] = t;
      flow_.push_back(std::make_unique<tbb::flow::continue_node<tbb::flow::continue_msg>>(
          *graph_, [this, t](const tbb::flow::continue_msg&) {
            const auto t0 = std::chrono::steady_clock::now();
            run_task(tasks_[t]);
            tasks_[t].seconds +=
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          }));
    }
    // The stage edges between tasks (inside a task the order is the insertion order). Tasks hold
    // consecutive stages and edges run forward, so the task graph has no cycle.
    std::vector<StageEdge> task_edges;
    for (const auto& e : edges_)
      if (task_of[e.from] != task_of[e.to])
        task_edges.push_back({task_of[e.from], task_of[e.to]});
    std::sort(task_edges.begin(), task_edges.end(), edge_order);
    task_edges.erase(std::unique(task_edges.begin(), task_edges.end()), task_edges.end());
    std::vector<bool> has_predecessor(tasks_.size(), false);
    for (const auto& e : task_edges) {
      tbb::flow::make_edge(*flow_[e.from], *flow_[e.to]);
      has_predecessor[e.to] = true;
    }
    for (std::size_t t = 0; t < tasks_.size(); ++t)
      if (!has_predecessor[t])
        tbb::flow::make_edge(*start_, *flow_[t]);
  }

  Buffer* particles_;
  const Cells* cells_;
  std::size_t grain_;
  tbb::task_arena* arena_;
  const std::vector<kernels::CellBlock>* blocks_ = nullptr;
  std::vector<Node> nodes_;
  std::vector<Task> tasks_;
  std::vector<StageEdge> edges_;
  std::vector<std::vector<bool>> ancestors_; // ancestors_[j][i]: i runs before j
  physics::StepInfo info_;
  std::unique_ptr<tbb::flow::graph> graph_;
  std::unique_ptr<tbb::flow::broadcast_node<tbb::flow::continue_msg>> start_;
  std::vector<std::unique_ptr<tbb::flow::continue_node<tbb::flow::continue_msg>>> flow_;
};

} // namespace biosph::graph
