#pragma once
// Errors from rasr's dependencies, translated at the public boundary: a function that calls into
// LibTorch, OpenCV or oneDNN catches whatever they throw and rethrows it as a rasr::Error, so a
// caller that catches rasr::Error sees every failure.
#include <cxxabi.h>

#include <cstdlib>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <typeinfo>

#include "rasr/error.hpp"

namespace rasr {

// A failure raised inside a dependency (LibTorch's c10::Error, OpenCV's cv::Exception, oneDNN,
// the allocator's std::bad_alloc), translated where it would leave a public rasr function; the
// message names that function and the origin and keeps the original text.
class DependencyError : public Error {
 public:
  explicit DependencyError(const std::string& what) : Error(ErrorKind::dependency, what) {}
};

// The exception being handled as a rasr::Error: itself when it is one, else a DependencyError
// "where: origin: original text". Call only inside a catch block:
//   try { ... } catch (...) { rasr::rethrow_as_error("Navigator::navigate"); }
[[noreturn]] inline void rethrow_as_error(const std::string& where) {
  auto origin = [] {
    const std::type_info* type = abi::__cxa_current_exception_type();
    if (!type) return std::string("unknown");
    int status = 0;
    std::unique_ptr<char, void (*)(void*)> name(abi::__cxa_demangle(type->name(), nullptr, nullptr, &status), std::free);
    const std::string n = status == 0 && name ? name.get() : type->name();
    if (n.rfind("c10::", 0) == 0) return "LibTorch (" + n + ")";
    if (n.rfind("cv::", 0) == 0) return "OpenCV (" + n + ")";
    if (n.rfind("dnnl::", 0) == 0) return "oneDNN (" + n + ")";
    return n;
  };
  try {
    throw;
  } catch (const Error&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw DependencyError(where + ": out of memory (std::bad_alloc)");
  } catch (const std::exception& e) {
    throw DependencyError(where + ": " + origin() + ": " + e.what());
  } catch (...) {
    throw DependencyError(where + ": " + origin() + " (not a std::exception)");
  }
}

}  // namespace rasr
