#pragma once
// RASR_API marks what rasr's shared library exports. rasr's compiled components are built with
// hidden visibility (-fvisibility=hidden -fvisibility-inlines-hidden) in every build, so
// librasr_navigator.so (BUILD_SHARED_LIBS=ON) exports only the marked API and none of the
// LibTorch, oneDNN, OpenCV, xtensor or Eigen code it holds; a static build links the same
// objects, so both builds share their compiles. The exception classes (rasr/error.hpp) are
// header-only and need no mark: libstdc++ matches a caught type_info by its name, so
// `catch (const rasr::ConfigError&)` in a consumer catches what the library throws
// (tests/package_consumer checks it against the shared library).
#if defined(__GNUC__) || defined(__clang__)
#define RASR_API __attribute__((visibility("default")))
#else
#define RASR_API
#endif
