#pragma once
// Structure-of-arrays particle storage (DESIGN.md "Data"), the non-owning views that stages and
// host codes use, and the Permutation that reorders every field at once.

#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/parallel_for.hpp"
#include "biosph/kernels/simd.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace biosph::kernels {

/// Every field array is 64-byte aligned and its length padded to a multiple of this many
/// elements (one AVX-512 register of floats), so a full batch load at any aligned index is valid.
inline constexpr std::size_t field_padding = 16;

inline constexpr std::size_t padded_size(std::size_t n) {
  return (n + field_padding - 1) / field_padding * field_padding;
}

template <class T>
using AlignedVector = std::vector<T, xsimd::aligned_allocator<T, 64>>;

/// A reordering of n particles: new index k holds what was at old index source(k).
class Permutation {
 public:
  Permutation() = default;
  explicit Permutation(std::vector<std::uint32_t> source)
      : source_(std::move(source)) {
    check_bijective();
  }

  std::size_t size() const { return source_.size(); }
  std::uint32_t source(std::size_t k) const { return source_[k]; }
  std::span<const std::uint32_t> sources() const { return source_; }
  bool is_identity() const { return identity_; }

  /// out[k] = in[source(k)]; in and out must not overlap. Chunks of k may run concurrently.
  template <class T>
  void apply(std::span<const T> in, std::span<T> out,
             const ParallelFor& parallel = serial_for) const {
    if (in.size() < size() || out.size() < size())
      throw std::invalid_argument("Permutation::apply: arrays shorter than the permutation");
    const std::uint32_t* src = source_.data();
    parallel(source_.size(), [&](std::size_t begin, std::size_t end) {
      for (std::size_t k = begin; k < end; ++k)
        out[k] = in[src[k]];
    });
  }

  /// Reorders v in place through scratch (resized to v's size if needed; reused across calls).
  template <class T, class Alloc>
  void apply_in_place(std::vector<T, Alloc>& v, std::vector<T, Alloc>& scratch,
                      const ParallelFor& parallel = serial_for) const {
    if (identity_)
      return;
    scratch.resize(v.size());
    apply(std::span<const T>(v), std::span<T>(scratch), parallel);
    for (std::size_t k = source_.size(); k < v.size(); ++k)
      scratch[k] = v[k]; // padding
    v.swap(scratch);
  }

  /// The permutation that undoes this one.
  Permutation inverse() const {
    std::vector<std::uint32_t> inv(source_.size());
    for (std::size_t k = 0; k < source_.size(); ++k)
      inv[source_[k]] = std::uint32_t(k);
    return Permutation(std::move(inv));
  }

  /// Mutable access for builders that fill the permutation in place (the cell-list sort);
  /// call finish() afterwards.
  std::vector<std::uint32_t>& storage() { return source_; }
  void finish() {
    identity_ = true;
    for (std::size_t k = 0; k < source_.size() && identity_; ++k)
      identity_ = source_[k] == k;
  }

 private:
  void check_bijective() {
    std::vector<char> seen(source_.size(), 0);
    for (auto s : source_) {
      if (s >= source_.size() || seen[s])
        throw std::invalid_argument("Permutation: source indices are not a bijection");
      seen[s] = 1;
    }
    finish();
  }

  std::vector<std::uint32_t> source_;
  bool identity_ = true;
};

// --- Views -----------------------------------------------------------------------------------

/// The live generation counter of a particle owner, for views that must notice a reorder.
struct WatchedGeneration {
  const std::uint64_t* counter;
};

/// Using a view after the particles it points at were reordered (its arrays may have moved).
class StaleView : public std::logic_error {
  using std::logic_error::logic_error;
};

/// Read-only access to field Tag in a view.
template <FieldTag Tag>
struct In {
  using tag = Tag;
  static constexpr bool writable = false;
};
/// Read-write access to field Tag in a view.
template <FieldTag Tag>
struct Out {
  using tag = Tag;
  static constexpr bool writable = true;
};

namespace detail {
template <class Access, class RealT, int Dim>
struct ViewColumn {
  using tag = typename Access::tag;
  using value = value_t<tag, RealT>;
  using pointer = std::conditional_t<Access::writable, value*, const value*>;
  static constexpr int components = tag::components(Dim);
  std::array<pointer, components> ptr{};
};

template <class Tag, class... Access>
inline constexpr std::size_t access_index() {
  constexpr bool match[] = {std::is_same_v<Tag, typename Access::tag>...};
  for (std::size_t k = 0; k < sizeof...(Access); ++k)
    if (match[k])
      return k;
  return sizeof...(Access);
}
} // namespace detail

/// Non-owning view of n particles: pointers to the fields named by Access (In<Tag> or
/// Out<Tag>), const for inputs. A stage takes exactly the view it declares; a host code builds
/// one over its own arrays with bind(). The generation says which particle ordering the arrays
/// hold (see ParticleBuffer::generation and CellList::check).
template <Real RealT, int Dim, class... Access>
class View {
  static_assert(Dim == 2 || Dim == 3, "biosph supports 2D and 3D");

 public:
  using real_type = RealT;
  static constexpr int dim = Dim;

  View() = default;
  /// A view of n particles whose arrays are in the order the host calls `generation`.
  explicit View(std::size_t n, std::uint64_t generation = 0)
      : n_(n)
      , generation_(generation) {}
  /// A view that also watches the owner's live generation counter (ParticleBuffer::view).
  View(std::size_t n, WatchedGeneration live)
      : n_(n)
      , generation_(*live.counter)
      , live_generation_(live.counter) {}

  std::size_t size() const { return n_; }
  std::uint64_t generation() const { return generation_; }

  /// Whether the view declares field Tag (for code shared by views of different sets).
  template <FieldTag Tag>
  static constexpr bool has() {
    return detail::access_index<Tag, Access...>() < sizeof...(Access);
  }

  /// Component c of field Tag (const pointer if the view only reads Tag).
  template <FieldTag Tag>
  auto get(int c = 0) const {
    return std::get<index<Tag>()>(columns_).ptr[c];
  }
  /// All components of field Tag.
  template <FieldTag Tag>
  auto get_all() const {
    return std::get<index<Tag>()>(columns_).ptr;
  }

  /// Points component c of field Tag at host memory holding at least size() values.
  template <FieldTag Tag, class Ptr>
  View& bind(int c, Ptr p) {
    auto& col = std::get<index<Tag>()>(columns_);
    if (c < 0 || c >= int(col.components))
      throw std::out_of_range(std::string("View::bind: field '") + Tag::name + "' has " +
                              std::to_string(col.components) + " components, not component " +
                              std::to_string(c));
    col.ptr[c] = p;
    return *this;
  }

  /// Throws StaleView if the owner reordered its particles after the view was taken, and
  /// std::invalid_argument if a field of the view was never bound (a host forgot an array).
  void validate() const {
    if (live_generation_ && *live_generation_ != generation_)
      throw StaleView("view taken at particle generation " + std::to_string(generation_) +
                      " used after the buffer moved on to generation " +
                      std::to_string(*live_generation_) + ": take a new view after a re-sort");
    (check_bound<Access>(), ...);
  }

 private:
  template <class Tag>
  static constexpr std::size_t index() {
    constexpr std::size_t k = detail::access_index<Tag, Access...>();
    static_assert(k < sizeof...(Access), "this view does not declare that field");
    return k;
  }
  template <class A>
  void check_bound() const {
    const auto& col = std::get<index<typename A::tag>()>(columns_);
    for (int c = 0; c < int(col.components); ++c)
      if (n_ > 0 && col.ptr[c] == nullptr)
        throw std::invalid_argument(std::string("view field '") + A::tag::name + "' component " +
                                    std::to_string(c) + " is not bound to an array");
  }

  std::size_t n_ = 0;
  std::uint64_t generation_ = 0;
  const std::uint64_t* live_generation_ = nullptr;
  std::tuple<detail::ViewColumn<Access, RealT, Dim>...> columns_;
};

// --- The owning buffer ---------------------------------------------------------------------------

namespace detail {
/// One field's arrays, one per component, behind a tag-free interface so that a buffer can hold
/// any set of fields (a physics module adds its own without touching kernels/).
template <class RealT>
struct ColumnBase {
  virtual ~ColumnBase() = default;
  virtual std::unique_ptr<ColumnBase> clone() const = 0;
  virtual FieldInfo info() const = 0;
  virtual void resize(std::size_t padded) = 0;
  virtual void permute(const Permutation& p, const ParallelFor& parallel,
                       AlignedVector<RealT>& scratch_real, AlignedVector<std::uint8_t>& scratch_u8,
                       AlignedVector<std::uint64_t>& scratch_u64) = 0;
  /// The raw bytes of component c's first n values (checkpoints).
  virtual std::span<std::byte> bytes(int c, std::size_t n) = 0;
};

template <class Tag, class RealT, int Dim>
struct Column final : ColumnBase<RealT> {
  using value = value_t<Tag, RealT>;
  std::array<AlignedVector<value>, Tag::components(Dim)> data;

  std::unique_ptr<ColumnBase<RealT>> clone() const override {
    return std::make_unique<Column>(*this);
  }
  FieldInfo info() const override {
    return {field_key<Tag>(), Tag::name, Tag::units, Tag::kind, Tag::shape, Tag::components(Dim)};
  }
  void resize(std::size_t padded) override {
    for (auto& v : data)
      v.resize(padded);
  }
  void permute(const Permutation& p, const ParallelFor& parallel,
               AlignedVector<RealT>& scratch_real, AlignedVector<std::uint8_t>& scratch_u8,
               AlignedVector<std::uint64_t>& scratch_u64) override {
    for (auto& v : data) {
      if constexpr (std::is_same_v<value, RealT>)
        p.apply_in_place(v, scratch_real, parallel);
      else if constexpr (std::is_same_v<value, std::uint8_t>)
        p.apply_in_place(v, scratch_u8, parallel);
      else
        p.apply_in_place(v, scratch_u64, parallel);
    }
  }
  std::span<std::byte> bytes(int c, std::size_t n) override {
    return std::as_writable_bytes(std::span<value>(data[std::size_t(c)].data(), n));
  }
};

template <class RealT, int Dim, class... Tags>
void add_columns(FieldList<Tags...>, auto& buffer) {
  (buffer.template add<Tags>(), ...);
}
} // namespace detail

/// A field that a buffer was asked for but does not hold (a const access before any stage or
/// model added it).
class MissingField : public std::logic_error {
  using std::logic_error::logic_error;
};

/// Owns one aligned, padded array per component of each field it holds: the core fields from
/// the start (CoreFields), any other field once add<Tag>() is called (a stage's view adds what
/// it declares when a pipeline takes the stage, a model adds its modules' fields). Adding a field
/// moves no other array, so views and cell lists stay valid. Reordering goes through apply(),
/// which permutes every field and advances generation(), so that a cell list built for the old
/// order is detected as stale instead of silently giving wrong neighbours.
template <Real RealT, int Dim>
class ParticleBuffer {
  static_assert(Dim == 2 || Dim == 3, "biosph supports 2D and 3D");

 public:
  using real_type = RealT;
  static constexpr int dim = Dim;

  explicit ParticleBuffer(std::size_t n = 0) {
    detail::add_columns<RealT, Dim>(CoreFields{}, *this);
    resize(n);
  }
  ParticleBuffer(const ParticleBuffer& other)
      : n_(other.n_)
      , generation_(other.generation_)
      , keys_(other.keys_)
      , starters_(other.starters_) {
    for (const auto& c : other.columns_)
      columns_.push_back(c->clone());
  }
  ParticleBuffer& operator=(const ParticleBuffer& other) {
    if (this != &other) {
      ParticleBuffer copy(other);
      *this = std::move(copy);
    }
    return *this;
  }
  ParticleBuffer(ParticleBuffer&&) noexcept = default;
  ParticleBuffer& operator=(ParticleBuffer&&) noexcept = default;

  std::size_t size() const { return n_; }
  std::uint64_t generation() const { return generation_; }

  /// Changes the particle count, keeping the first min(old, n) particles; new ones are zero.
  /// Capacity is kept when shrinking, so repeated resizes do not reallocate.
  void resize(std::size_t n) {
    n_ = n;
    for (auto& c : columns_)
      c->resize(padded_size(n));
    ++generation_;
  }

  /// Adds field Tag (zero, or as its tag starts it: CopiedAtStart, IdentityAtStart) unless the
  /// buffer holds it already. Not safe while another thread reads the buffer's field list.
  template <FieldTag Tag>
  void add() {
    if (find(field_key<Tag>()))
      return;
    auto column = std::make_unique<detail::Column<Tag, RealT, Dim>>();
    column->resize(padded_size(n_));
    keys_.push_back(field_key<Tag>());
    columns_.push_back(std::move(column));
    start<Tag>();
  }
  /// Adds every field of a list.
  template <class... Tags>
  void add(FieldList<Tags...>) {
    (add<Tags>(), ...);
  }
  template <FieldTag Tag>
  bool has() const {
    return find(field_key<Tag>()) != nullptr;
  }

  /// Component c of field Tag; the non-const access adds the field if the buffer lacks it.
  template <FieldTag Tag>
  std::span<value_t<Tag, RealT>> span(int c = 0) {
    add<Tag>();
    return {column<Tag>().data[c].data(), n_};
  }
  template <FieldTag Tag>
  std::span<const value_t<Tag, RealT>> span(int c = 0) const {
    return {column<Tag>().data[c].data(), n_};
  }

  /// The fields held, in the order they were added (the core fields first).
  std::vector<FieldInfo> fields() const {
    std::vector<FieldInfo> out;
    for (const auto& c : columns_)
      out.push_back(c->info());
    return out;
  }
  /// The raw bytes of component c of the field named by key (checkpoints); MissingField if the
  /// buffer does not hold it.
  std::span<std::byte> bytes(FieldKey key, int c) {
    auto* col = find(key);
    if (!col)
      throw MissingField("ParticleBuffer::bytes: no such field");
    return col->bytes(c, n_);
  }
  std::span<const std::byte> bytes(FieldKey key, int c) const {
    return const_cast<ParticleBuffer*>(this)->bytes(key, c);
  }
  /// Bytes held per particle, over every field held.
  std::size_t bytes_per_particle() const {
    std::size_t b = 0;
    for (const auto& c : columns_) {
      const auto f = c->info();
      b += std::size_t(f.components) * (f.kind == FieldKind::real ? sizeof(RealT)
                                        : f.kind == FieldKind::u8 ? 1
                                                                  : 8);
    }
    return b;
  }

  /// Sets every field that starts as a copy or the identity to its start value, for all
  /// particles (ParticleSet::write calls this after writing the core fields).
  void start_fields() {
    for (auto& s : starters_)
      s(*this);
  }

  /// Reorders every field by p (new k <- old p.source(k)) and advances the generation; each
  /// array is permuted in chunks that `parallel` may run concurrently.
  void apply(const Permutation& p, const ParallelFor& parallel = serial_for) {
    if (p.size() != n_)
      throw std::invalid_argument("ParticleBuffer::apply: permutation of " +
                                  std::to_string(p.size()) + " particles applied to " +
                                  std::to_string(n_));
    if (p.is_identity())
      return; // order unchanged: views and cell lists stay valid
    for (auto& c : columns_)
      c->permute(p, parallel, scratch_real_, scratch_u8_, scratch_u64_);
    ++generation_;
  }

  /// A view of the declared fields (added if the buffer lacks them), stamped with the current
  /// generation; it refuses to be used once the buffer is reordered or resized (StaleView).
  template <class... Access>
  View<RealT, Dim, Access...> view() {
    View<RealT, Dim, Access...> v(n_, WatchedGeneration{&generation_});
    (bind_all<Access>(v), ...);
    return v;
  }

 private:
  detail::ColumnBase<RealT>* find(FieldKey key) const {
    for (std::size_t k = 0; k < keys_.size(); ++k)
      if (keys_[k] == key)
        return columns_[k].get();
    return nullptr;
  }
  template <class Tag>
  detail::Column<Tag, RealT, Dim>& column() const {
    auto* c = find(field_key<Tag>());
    if (!c)
      throw MissingField(std::string("the particle buffer holds no field '") + Tag::name +
                         "': a stage or the model must add it first");
    return static_cast<detail::Column<Tag, RealT, Dim>&>(*c);
  }
  template <class Tag>
  void start() {
    if constexpr (CopiedAtStart<Tag> || IdentityAtStart<Tag>) {
      auto set = [](ParticleBuffer& b) {
        for (int c = 0; c < Tag::components(Dim); ++c) {
          auto out = b.template span<Tag>(c);
          if constexpr (CopiedAtStart<Tag>) {
            const auto in = b.template span<typename Tag::initial_copy_of>(c);
            std::copy(in.begin(), in.end(), out.begin());
          } else {
            const bool diagonal = c % (Dim + 1) == 0; // row-major Dim x Dim
            std::fill(out.begin(), out.end(), diagonal ? RealT(1) : RealT(0));
          }
        }
      };
      set(*this);
      starters_.push_back(set);
    }
  }
  template <class A, class V>
  void bind_all(V& v) {
    auto& col = (add<typename A::tag>(), column<typename A::tag>());
    for (int c = 0; c < int(col.data.size()); ++c)
      v.template bind<typename A::tag>(c, col.data[c].data());
  }

  std::size_t n_ = 0;
  std::uint64_t generation_ = 0;
  std::vector<FieldKey> keys_;
  std::vector<std::unique_ptr<detail::ColumnBase<RealT>>> columns_;
  std::vector<void (*)(ParticleBuffer&)> starters_;
  AlignedVector<RealT> scratch_real_;
  AlignedVector<std::uint8_t> scratch_u8_;
  AlignedVector<std::uint64_t> scratch_u64_;
};

} // namespace biosph::kernels
