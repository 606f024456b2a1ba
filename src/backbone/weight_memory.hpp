#pragma once
// Where a model's weights live while it loads and after: the packed weights in one arena of
// large blocks, and the checkpoint's plain tensors in a pool of buffers reused from tensor to
// tensor. Both map their blocks themselves, 2 MiB aligned and with MADV_HUGEPAGE, so that the
// 2-3 GB a load writes fault in 2 MiB pages (about 500x fewer faults) where transparent huge
// pages are in `madvise` or `always` mode; where they are off the same code runs on 4 KiB pages.
// The memory is the model's own: no process-wide setting is changed. Torch-free; internal to
// rasr::backbone.
#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

namespace rasr::backbone::memory {

// Anonymous memory of `bytes` (rounded up to 2 MiB), 2 MiB aligned, asked for huge pages.
// Throws std::bad_alloc when the system refuses it.
class Block {
 public:
  Block() = default;
  explicit Block(std::size_t bytes);
  ~Block();
  Block(Block&& other) noexcept;
  Block& operator=(Block&& other) noexcept;
  Block(const Block&) = delete;
  Block& operator=(const Block&) = delete;
  void* data() const noexcept { return data_; }
  std::size_t size() const noexcept { return size_; }

 private:
  void* data_ = nullptr;
  std::size_t size_ = 0;
};

// Bump allocation in blocks of at least `block_bytes`; nothing is freed before the arena, which
// fits weights: they live as long as the model. 64-byte aligned (oneDNN's packed layouts).
// Thread-safe.
class Arena {
 public:
  explicit Arena(std::size_t block_bytes = std::size_t(64) << 20) : block_bytes_(block_bytes) {}
  void* allocate(std::size_t bytes);
  std::size_t blocks() const;
  std::size_t allocated_bytes() const;  // handed out so far

 private:
  mutable std::mutex mutex_;
  std::size_t block_bytes_;
  std::vector<Block> blocks_;
  std::size_t used_ = 0;  // in the last block
  std::size_t allocated_ = 0;
};

// Buffers for the plain tensors a load reads one after another: one given back is handed out
// again for a request it fits without wasting more than a quarter of it, so the pool grows to
// the largest set alive at once (one block's or one head's tensors), not to the checkpoint's
// size. A buffer outliving the pool (a tensor a layer keeps) is unmapped with its last owner.
class Pool : public std::enable_shared_from_this<Pool> {
 public:
  // A buffer of at least `bytes`, given back when the returned pointer is destroyed.
  std::shared_ptr<void> take(std::size_t bytes);
  // Unmaps the buffers given back and not yet handed out again: once a load is past its largest
  // tensors, so that their buffers do not stay resident beside the packed weights.
  void trim();
  std::size_t mapped_bytes() const;  // all buffers made so far, in use or free
  std::size_t buffers() const;

 private:
  mutable std::mutex mutex_;
  std::vector<Block> free_;
  std::size_t mapped_ = 0, buffers_ = 0;
};

// The arena a load packs weights into: set on the loading thread for the scope's life, and
// captured by each layer's weights as they are made (onednn::PackedLinear and friends). Without
// one, weights are allocated by oneDNN itself.
std::shared_ptr<Arena> current_arena();
class ArenaScope {
 public:
  explicit ArenaScope(std::shared_ptr<Arena> arena);
  ~ArenaScope();
  ArenaScope(const ArenaScope&) = delete;
  ArenaScope& operator=(const ArenaScope&) = delete;

 private:
  std::shared_ptr<Arena> previous_;
};

}  // namespace rasr::backbone::memory
