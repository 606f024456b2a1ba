#pragma once
// One exception hierarchy for the whole library: catch rasr::Error to handle any rasr failure.
// Every message carries its context (file, row, JSON path, tensor name) so a user can act on it.
#include <stdexcept>
#include <string>

namespace rasr {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A configuration or model file that is missing, malformed or inconsistent.
class ConfigError : public Error {
 public:
  using Error::Error;
};

// Input data (CSV rows, images, arrays) that cannot be used.
class InputError : public Error {
 public:
  using Error::Error;
};

// A file container or serialisation format (zip, pickle, npy, safetensors) that cannot be read.
class FormatError : public Error {
 public:
  using Error::Error;
};

// A caller broke a documented precondition (wrong sizes, invalid parameters).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

}  // namespace rasr
