#pragma once
// Rows that are computed in any order but written in manifest order. A row that is ready before
// the rows ahead of it waits in "<out>.pending" (appended and synced with every block, indexed in
// memory by offset), so memory stays small and a crash loses at most one block: a resumed run
// takes the waiting rows back from that file. rasr-extract's feature and heading tables.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "rasr/io/feature_table.hpp"

namespace rasr::io {

class OrderedTable {
 public:
  // `table` is the (resumed or new) table; with `resume` the rows waiting in its .pending file
  // are taken back, else that file is removed.
  OrderedTable(TableWriter& table, bool resume);
  ~OrderedTable();
  OrderedTable(const OrderedTable&) = delete;
  OrderedTable& operator=(const OrderedTable&) = delete;

  // In the table or waiting.
  bool has(std::size_t manifest_index) const;
  // The rows this run writes, in manifest order (none of them in the table yet).
  void expect(std::vector<std::size_t> order);
  // A finished line (line end included) of a row; ignored when the row is already there.
  void put(std::size_t manifest_index, std::string_view line);
  // Rows written or set aside since the last sync.
  std::size_t unsynced() const noexcept { return unsynced_; }
  void flush();
  // Writes the table; every expected row must have been put.
  void commit();

 private:
  void drain();
  std::string read_pending(std::uint64_t offset, std::uint32_t length) const;

  TableWriter& table_;
  std::filesystem::path pending_path_;
  int fd_ = -1;
  std::uint64_t pending_size_ = 0;
  std::unordered_map<std::size_t, std::pair<std::uint64_t, std::uint32_t>> pending_;  // offset, length
  std::vector<std::size_t> order_;
  std::size_t next_ = 0;
  std::size_t unsynced_ = 0;
};

}  // namespace rasr::io
