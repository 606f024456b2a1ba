#pragma once
// One exception hierarchy for the whole library: catch rasr::Error to handle any rasr failure.
// Every message carries its context (file, row, JSON path, tensor name) so a user can act on it.
//
// Message rule: a message starts with its most specific context, never with "rasr": the file
// ("<path>: row 12: ...") where a file is at fault, else the public function named from inside
// namespace rasr ("image::crop: ...", "backbone::Mast3r::decode: ..."). The tools add
// "rasr-<tool>: error: " in front, and the type already says the error is rasr's.
#include <cerrno>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <system_error>

namespace rasr {

// What kind of failure an Error is, one per class below, so a caller can branch on it without
// a chain of dynamic_casts (in the manner of abseil's StatusCode). Each tells the caller what to
// fix: the call, the data, the model files, the disk, or (dependency, internal) nothing they
// control.
enum class ErrorKind {
  internal,          // rasr::Error itself: no more specific kind applies
  invalid_argument,  // InvalidArgument: the caller broke a documented precondition
  invalid_input,     // InputError: data (CSV rows, images, arrays) that cannot be used
  config,            // ConfigError: a configuration or model file that is missing or inconsistent
  format,            // FormatError: a container or serialisation that cannot be read
  io,                // IoError: the operating system refused a file operation (path, errno)
  dependency,        // DependencyError (rasr/dependency_error.hpp): LibTorch, OpenCV, the allocator
};

// "internal", "invalid_argument", ...: the enumerator's name.
constexpr const char* to_string(ErrorKind kind) noexcept {
  switch (kind) {
    case ErrorKind::invalid_argument: return "invalid_argument";
    case ErrorKind::invalid_input: return "invalid_input";
    case ErrorKind::config: return "config";
    case ErrorKind::format: return "format";
    case ErrorKind::io: return "io";
    case ErrorKind::dependency: return "dependency";
    case ErrorKind::internal: break;
  }
  return "internal";
}

// "Error", "InvalidArgument", "InputError", ...: the C++ (and Python) class of that kind.
constexpr const char* class_name(ErrorKind kind) noexcept {
  switch (kind) {
    case ErrorKind::invalid_argument: return "InvalidArgument";
    case ErrorKind::invalid_input: return "InputError";
    case ErrorKind::config: return "ConfigError";
    case ErrorKind::format: return "FormatError";
    case ErrorKind::io: return "IoError";
    case ErrorKind::dependency: return "DependencyError";
    case ErrorKind::internal: break;
  }
  return "Error";
}

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : Error(ErrorKind::internal, what) {}
  explicit Error(const char* what) : Error(ErrorKind::internal, what) {}
  ErrorKind kind() const noexcept { return kind_; }

 protected:
  Error(ErrorKind kind, const std::string& what) : std::runtime_error(what), kind_(kind) {}

 private:
  ErrorKind kind_;
};

// A configuration or model file that is missing, malformed or inconsistent.
class ConfigError : public Error {
 public:
  explicit ConfigError(const std::string& what) : Error(ErrorKind::config, what) {}
};

// Input data (CSV rows, images, arrays) that cannot be used.
class InputError : public Error {
 public:
  explicit InputError(const std::string& what) : Error(ErrorKind::invalid_input, what) {}
};

// A file container or serialisation format (zip, pickle, npy, safetensors) that cannot be read.
class FormatError : public Error {
 public:
  explicit FormatError(const std::string& what) : Error(ErrorKind::format, what) {}
};

// A caller broke a documented precondition (wrong sizes, invalid parameters).
class InvalidArgument : public Error {
 public:
  explicit InvalidArgument(const std::string& what) : Error(ErrorKind::invalid_argument, what) {}
};

// The operating system refused an operation on a file (open, read, write, sync, rename). The
// message is "<path>: <what>: <the errno text>"; path() and error_number() give the parts.
class IoError : public Error {
 public:
  IoError(const std::filesystem::path& path, int error_number, const std::string& what)
      : Error(ErrorKind::io, path.string() + ": " + what + ": " + std::generic_category().message(error_number)),
        path_(std::make_shared<const std::filesystem::path>(path)),
        error_number_(error_number) {}
  const std::filesystem::path& path() const noexcept { return *path_; }
  int error_number() const noexcept { return error_number_; }  // the errno value

 private:
  std::shared_ptr<const std::filesystem::path> path_;  // shared: copying an exception must not throw
  int error_number_;
};

}  // namespace rasr
