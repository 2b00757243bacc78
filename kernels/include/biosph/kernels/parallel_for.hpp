#pragma once
// The hook through which particle loops of the kernel core (the rebuild's key computation and
// field permutation) can be split across threads while kernels/ knows no threading library:
// the caller passes how to run chunks. graph::parallel_chunks() runs them on oneTBB; a host
// code can pass its own; serial_for runs everything in the calling thread.

#include <cstddef>
#include <functional>

namespace biosph::kernels {

/// Work on the particles [begin, end).
using ChunkBody = std::function<void(std::size_t begin, std::size_t end)>;
/// Calls body on chunks that cover [0, n) exactly once; chunks may run concurrently.
using ParallelFor = std::function<void(std::size_t n, const ChunkBody& body)>;

/// Runs the whole range as one chunk in the calling thread.
inline void serial_for(std::size_t n, const ChunkBody& body) {
  if (n > 0)
    body(0, n);
}

} // namespace biosph::kernels
