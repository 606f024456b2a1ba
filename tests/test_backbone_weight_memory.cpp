// Where a load puts the weights (src/backbone/weight_memory.hpp): huge-page-aligned blocks asked
// for huge pages, the packed weights' bump arena, and the pool whose buffers a load reuses from
// tensor to tensor, so that it grows to the largest set alive at once, not to the checkpoint.
#include <catch2/catch.hpp>


#include <cstdint>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "../src/backbone/weight_memory.hpp"  // white-box: internal to rasr::backbone

namespace memory = rasr::backbone::memory;

namespace {

constexpr std::size_t kHuge = std::size_t(2) << 20;

// The VmFlags of the mapping that holds `p` (/proc/self/smaps), or "" when none does.
std::string vm_flags(const void* p) {
  const auto at = reinterpret_cast<std::uintptr_t>(p);
  std::ifstream smaps("/proc/self/smaps");
  bool inside = false;
  for (std::string line; std::getline(smaps, line);) {
    std::uintptr_t lo = 0, hi = 0;
    char dash = 0;
    std::istringstream range(line);
    if (line.find('-') != std::string::npos && (range >> std::hex >> lo >> dash >> hi) && dash == '-' &&
        line.find(':') > line.find(' ')) {
      inside = lo <= at && at < hi;
      continue;
    }
    if (inside && line.rfind("VmFlags:", 0) == 0) return line;
  }
  return "";
}

// Whether this kernel honours MADV_HUGEPAGE (THP built in and not "never").
bool thp_usable() {
  std::ifstream f("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string modes;
  if (!std::getline(f, modes)) return false;
  return modes.find("[never]") == std::string::npos;
}

}  // namespace

TEST_CASE("weight memory: a block is 2 MiB aligned, rounded up to 2 MiB and asked for huge pages") {
  memory::Block block(3 * kHuge + 5);
  REQUIRE(block.data());
  CHECK(reinterpret_cast<std::uintptr_t>(block.data()) % kHuge == 0);
  CHECK(block.size() == 4 * kHuge);
  std::memset(block.data(), 7, block.size());  // all of it is writable
  if (thp_usable()) {
    CHECK(vm_flags(block.data()).find(" hg") != std::string::npos);
  } else {
    WARN("transparent huge pages are off here: the block runs on 4 KiB pages");
  }
  memory::Block moved = std::move(block);
  CHECK(block.data() == nullptr);
  CHECK(moved.size() == 4 * kHuge);
}

TEST_CASE("weight memory: the arena hands out disjoint, 64-byte aligned pieces, in few blocks") {
  memory::Arena arena(8 * kHuge);
  std::vector<std::pair<char*, std::size_t>> pieces;
  for (std::size_t bytes : {std::size_t(1), std::size_t(100), kHuge, 3 * kHuge + 1, std::size_t(65), 9 * kHuge}) {
    char* p = static_cast<char*>(arena.allocate(bytes));
    CHECK(reinterpret_cast<std::uintptr_t>(p) % 64 == 0);
    std::memset(p, static_cast<int>(pieces.size()), bytes);
    pieces.emplace_back(p, bytes);
  }
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    CHECK(static_cast<unsigned char>(pieces[i].first[0]) == i);  // nothing later overwrote it
    CHECK(static_cast<unsigned char>(pieces[i].first[pieces[i].second - 1]) == i);
  }
  // 1 + 100 + 2 MiB + 6 MiB + 65 bytes fit the first 16 MiB block, the 18 MiB one gets its own.
  CHECK(arena.blocks() == 2);
  // Each piece rounded up to 64 bytes: 64 + 128 + 2 MiB + (6 MiB + 64) + 128 + 18 MiB.
  CHECK(arena.allocated_bytes() == 13 * kHuge + 384);
}

TEST_CASE("weight memory: the pool reuses a given-back buffer it fits, and grows only for what is alive") {
  auto pool = std::make_shared<memory::Pool>();
  const void* first = nullptr;
  {
    std::shared_ptr<void> a = pool->take(12 << 20);
    first = a.get();
    CHECK(reinterpret_cast<std::uintptr_t>(first) % kHuge == 0);
  }
  // One tensor after another, as a load reads them: one buffer serves every one it fits.
  for (int i = 0; i < 5; ++i) {
    std::shared_ptr<void> b = pool->take((11 << 20) + i);
    CHECK(b.get() == first);
  }
  CHECK(pool->buffers() == 1);
  {
    // Two alive at once need two; a much smaller request does not take a large buffer.
    std::shared_ptr<void> a = pool->take(12 << 20), b = pool->take(12 << 20);
    CHECK(a.get() != b.get());
    std::shared_ptr<void> small = pool->take(1 << 20);
    CHECK(small.get() != a.get());
    CHECK(small.get() != b.get());
  }
  CHECK(pool->buffers() == 3);
  CHECK(pool->mapped_bytes() == 2 * (12u << 20) + kHuge);
  // A buffer a layer keeps outlives the pool and stays usable.
  std::shared_ptr<void> kept = pool->take(4 << 20);
  pool.reset();
  std::memset(kept.get(), 1, 4 << 20);
  CHECK(static_cast<unsigned char*>(kept.get())[(4 << 20) - 1] == 1);
}

TEST_CASE("weight memory: trimming the pool unmaps the buffers given back, not those in use") {
  auto pool = std::make_shared<memory::Pool>();
  std::shared_ptr<void> in_use = pool->take(6 << 20);
  void* given_back = nullptr;
  {
    std::shared_ptr<void> big = pool->take(40 << 20);
    given_back = big.get();
    std::memset(big.get(), 3, 40 << 20);
  }
  CHECK(vm_flags(given_back) != "");  // still mapped: the pool keeps it for the next tensor
  pool->trim();
  CHECK(vm_flags(given_back) == "");  // gone from the process
  REQUIRE(vm_flags(in_use.get()) != "");
  std::memset(in_use.get(), 5, 6 << 20);  // the one in use is untouched and writable
  CHECK(static_cast<unsigned char*>(in_use.get())[(6 << 20) - 1] == 5);
  // The pool serves the next request of that size with a new buffer, and in_use's comes back to it.
  std::shared_ptr<void> again = pool->take(40 << 20);
  std::memset(again.get(), 1, 40 << 20);
  CHECK(pool->buffers() == 3);
  const void* kept = in_use.get();
  in_use.reset();
  CHECK(pool->take(6 << 20).get() == kept);
  pool->trim();  // nothing in use is lost
  CHECK(static_cast<unsigned char*>(again.get())[0] == 1);
}

TEST_CASE("weight memory: the arena scope is the loading thread's, and nests") {
  CHECK(memory::current_arena() == nullptr);
  auto outer = std::make_shared<memory::Arena>();
  {
    memory::ArenaScope a(outer);
    CHECK(memory::current_arena() == outer);
    {
      auto inner = std::make_shared<memory::Arena>();
      memory::ArenaScope b(inner);
      CHECK(memory::current_arena() == inner);
    }
    CHECK(memory::current_arena() == outer);
  }
  CHECK(memory::current_arena() == nullptr);
}
