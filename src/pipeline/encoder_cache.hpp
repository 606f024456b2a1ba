#pragma once
// A bounded LRU of encoder outputs, keyed by resolved image path and working size.
#include <cstddef>
#include <list>
#include <string>
#include <unordered_map>
#include <utility>

#include "rasr/backbone.hpp"

namespace rasr::pipeline::detail {

class EncoderCache {
 public:
  explicit EncoderCache(std::size_t capacity_bytes) : capacity_(capacity_bytes) {}

  // The entry of `key`, made the most recently used; empty when absent.
  backbone::EncodedImage find(const std::string& key) {
    const auto it = index_.find(key);
    if (it == index_.end()) return {};
    entries_.splice(entries_.begin(), entries_, it->second);
    return it->second->second;
  }

  // Adds an entry, evicting the least recently used ones until it fits. An entry larger than the
  // whole capacity is not kept.
  void insert(const std::string& key, const backbone::EncodedImage& image) {
    if (index_.count(key) || image.bytes() > capacity_) return;
    while (bytes_ + image.bytes() > capacity_ && !entries_.empty()) {
      bytes_ -= entries_.back().second.bytes();
      index_.erase(entries_.back().first);
      entries_.pop_back();
    }
    entries_.emplace_front(key, image);
    index_[key] = entries_.begin();
    bytes_ += image.bytes();
    if (bytes_ > peak_) peak_ = bytes_;
    if (image.bytes() > largest_) largest_ = image.bytes();
  }

  std::size_t capacity() const noexcept { return capacity_; }
  std::size_t bytes() const noexcept { return bytes_; }
  std::size_t peak_bytes() const noexcept { return peak_; }
  std::size_t largest_entry() const noexcept { return largest_; }
  std::size_t size() const noexcept { return index_.size(); }

 private:
  using Entry = std::pair<std::string, backbone::EncodedImage>;
  std::size_t capacity_, bytes_ = 0, peak_ = 0, largest_ = 0;
  std::list<Entry> entries_;  // most recently used first
  std::unordered_map<std::string, std::list<Entry>::iterator> index_;
};

}  // namespace rasr::pipeline::detail
