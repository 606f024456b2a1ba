#pragma once
// Every input file is opened through here. A named pipe, a device or a directory given where a
// file is expected would block the open forever or fail far from the cause; these accept only
// a regular file, without ever blocking (the open is non-blocking, then fstat decides).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>

#include "rasr/error.hpp"

namespace rasr::formats {

// The size of `path` when it is a regular file. Throws rasr::IoError (path, errno) when the OS
// refuses to open it, and the error of `kind` ("<path>: a directory, not a regular file", "a
// named pipe (FIFO)", "a device", ...) when it is not a regular file.
std::uint64_t require_regular_file(const std::filesystem::path& path, ErrorKind kind = ErrorKind::invalid_input);

// `path` opened for binary reading with stdio, checked as by require_regular_file; `size`, when
// given, receives its size. The caller fcloses it.
std::FILE* open_input_file(const std::filesystem::path& path, ErrorKind kind = ErrorKind::invalid_input,
                           std::uint64_t* size = nullptr);

// The whole of `path`, checked as by require_regular_file, refused (error of `kind`) when larger
// than `max_bytes`: the limit is checked against the file's real size before anything is read.
std::string read_input_file(const std::filesystem::path& path, std::uint64_t max_bytes,
                            ErrorKind kind = ErrorKind::invalid_input);

// Throws the rasr::Error subclass of `kind` with `what` (IoError, which needs an errno, is not
// a kind this takes: it gives rasr::Error).
[[noreturn]] void throw_error(ErrorKind kind, const std::string& what);

}  // namespace rasr::formats
