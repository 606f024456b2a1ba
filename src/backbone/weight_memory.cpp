#include "weight_memory.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <new>
#include <utility>

namespace rasr::backbone::memory {
namespace {

constexpr std::size_t kHuge = std::size_t(2) << 20;

std::size_t round_up(std::size_t bytes, std::size_t to) { return (bytes + to - 1) / to * to; }

thread_local std::shared_ptr<Arena> current;

}  // namespace

Block::Block(std::size_t bytes) {
  const std::size_t size = round_up(std::max<std::size_t>(bytes, 1), kHuge);
  // Over-map by one huge page and trim both ends: mmap itself only promises 4 KiB alignment.
  void* raw = mmap(nullptr, size + kHuge, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (raw == MAP_FAILED) throw std::bad_alloc();
  const auto start = reinterpret_cast<std::uintptr_t>(raw);
  const std::uintptr_t aligned = round_up(start, kHuge);
  if (aligned > start) munmap(raw, aligned - start);
  if (const std::size_t tail = start + size + kHuge - (aligned + size)) munmap(reinterpret_cast<void*>(aligned + size), tail);
  data_ = reinterpret_cast<void*>(aligned);
  size_ = size;
  // Refused where THP is off or not built: then 4 KiB pages, the same memory otherwise.
  (void)madvise(data_, size_, MADV_HUGEPAGE);
}

Block::~Block() {
  if (data_) munmap(data_, size_);
}

Block::Block(Block&& other) noexcept : data_(std::exchange(other.data_, nullptr)), size_(std::exchange(other.size_, 0)) {}

Block& Block::operator=(Block&& other) noexcept {
  if (this != &other) {
    if (data_) munmap(data_, size_);
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
  }
  return *this;
}

void* Arena::allocate(std::size_t bytes) {
  constexpr std::size_t kAlign = 64;
  bytes = round_up(std::max<std::size_t>(bytes, 1), kAlign);
  std::lock_guard<std::mutex> lock(mutex_);
  if (blocks_.empty() || blocks_.back().size() - used_ < bytes) {
    blocks_.emplace_back(std::max(bytes, block_bytes_));
    used_ = 0;
  }
  void* p = static_cast<char*>(blocks_.back().data()) + used_;
  used_ += bytes;
  allocated_ += bytes;
  return p;
}

std::size_t Arena::blocks() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return blocks_.size();
}

std::size_t Arena::allocated_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return allocated_;
}

namespace {
// A pool buffer in use: given back to its pool when the last owner lets go, unmapped if the pool
// is gone.
struct Lent {
  Block block;
  std::weak_ptr<Pool> pool;
  std::function<void(Block&&)> give_back;
  ~Lent() {
    if (auto p = pool.lock()) give_back(std::move(block));
  }
};
}  // namespace

std::shared_ptr<void> Pool::take(std::size_t bytes) {
  const std::size_t want = round_up(std::max<std::size_t>(bytes, 1), kHuge);
  Block block;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto best = free_.end();
    for (auto it = free_.begin(); it != free_.end(); ++it)
      if (it->size() >= want && want >= it->size() / 4 * 3 && (best == free_.end() || it->size() < best->size())) best = it;
    if (best != free_.end()) {
      block = std::move(*best);
      free_.erase(best);
    }
  }
  if (!block.data()) {
    block = Block(want);
    std::lock_guard<std::mutex> lock(mutex_);
    mapped_ += block.size();
    ++buffers_;
  }
  auto lent = std::make_shared<Lent>();
  lent->block = std::move(block);
  lent->pool = weak_from_this();
  Pool* self = this;
  lent->give_back = [self](Block&& b) {
    std::lock_guard<std::mutex> lock(self->mutex_);
    self->free_.push_back(std::move(b));
  };
  void* data = lent->block.data();
  return std::shared_ptr<void>(std::move(lent), data);
}

void Pool::trim() {
  std::vector<Block> unused;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    unused.swap(free_);
  }
}  // unmapped here, outside the lock

std::size_t Pool::mapped_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return mapped_;
}

std::size_t Pool::buffers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return buffers_;
}

std::shared_ptr<Arena> current_arena() { return current; }

ArenaScope::ArenaScope(std::shared_ptr<Arena> arena) : previous_(std::exchange(current, std::move(arena))) {}
ArenaScope::~ArenaScope() { current = std::move(previous_); }

}  // namespace rasr::backbone::memory
