#pragma once
// Overflow-checked size arithmetic for extents read from files: a hostile header must not make
// a product wrap into a small, plausible size that then passes a bounds check.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

namespace rasr {

// a * b, or nullopt when it overflows int64.
inline std::optional<std::int64_t> checked_mul(std::int64_t a, std::int64_t b) noexcept {
  std::int64_t out;
  if (__builtin_mul_overflow(a, b, &out)) return std::nullopt;
  return out;
}

// a + b, or nullopt when it overflows int64.
inline std::optional<std::int64_t> checked_add(std::int64_t a, std::int64_t b) noexcept {
  std::int64_t out;
  if (__builtin_add_overflow(a, b, &out)) return std::nullopt;
  return out;
}

// Product of non-negative extents; nullopt for a negative extent or when the extents, zeros left
// out, multiply beyond int64: an empty array of shape (0, 2^40, 2^40) has no elements, but its
// row strides still overflow (xtensor computes them), so such a shape is refused too.
inline std::optional<std::int64_t> checked_element_count(const std::vector<std::int64_t>& shape) noexcept {
  std::int64_t nonzero = 1;
  bool empty = false;
  for (std::int64_t d : shape) {
    if (d < 0) return std::nullopt;
    if (d == 0) {
      empty = true;
      continue;
    }
    const auto next = checked_mul(nonzero, d);
    if (!next) return std::nullopt;
    nonzero = *next;
  }
  return empty ? 0 : nonzero;
}

// count elements of `item` bytes each, as a byte count; nullopt when negative or when it
// overflows (the limit is int64 so that the result also fits ptrdiff_t and file offsets).
inline std::optional<std::size_t> checked_byte_count(std::int64_t count, std::size_t item) noexcept {
  if (count < 0 || item > static_cast<std::size_t>(std::numeric_limits<std::int64_t>::max())) return std::nullopt;
  const auto bytes = checked_mul(count, static_cast<std::int64_t>(item));
  if (!bytes) return std::nullopt;
  return static_cast<std::size_t>(*bytes);
}

// Bytes of a dense array of `shape`; nullopt when any step overflows or an extent is negative.
inline std::optional<std::size_t> checked_array_bytes(const std::vector<std::int64_t>& shape,
                                                      std::size_t item) noexcept {
  const auto n = checked_element_count(shape);
  if (!n) return std::nullopt;
  return checked_byte_count(*n, item);
}

}  // namespace rasr
