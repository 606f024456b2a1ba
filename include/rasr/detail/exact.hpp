#pragma once
// RASR_EXACT_BEGIN ... RASR_EXACT_END: the code between them is compiled without floating-point
// contraction (a * b + c fused into one FMA, rounded once instead of twice), whatever the
// consumer's flags. The exact paths (descriptor statistics, the heads' reference arithmetic,
// stacker, calibrator, heading transform, decoder, metrics) promise the reference's bits, and
// they are header templates compiled in the consumer's translation units: GCC contracts by
// default wherever the target has FMA (-march=native on x86-64, every aarch64 build), clang
// inside one expression, so a build flag on rasr's own targets could not keep them exact.
//
// GCC: `optimize("fp-contract=off")` on every function defined in the region, templates and
// lambdas included. GCC does not inline such a function into a caller compiled with other
// options (its arithmetic would then be contracted by the caller's rules); code without the
// attribute (Eigen, the standard library) still inlines into it. Keep whole call chains inside a
// region, and no #include inside one, or the included header's functions get the attribute too.
// clang: `#pragma clang fp contract(off)`, which travels with the code through inlining; it is
// ignored under -ffp-contract=fast (use fast-honor-pragmas). -ffast-math breaks exactness by
// other means (NaN tests, reassociation) and is not supported for these paths.
// Kernels that use FMA on purpose (rasr/heads/detail/avx2_fma.hpp, the backbone's attention) call
// intrinsics, which these pragmas do not touch, and stay outside the regions.
// The pairs nest (push/pop); checked by the -march=native and clang builds of scripts/test.sh.
#if defined(__clang__)
#define RASR_EXACT_BEGIN _Pragma("float_control(push)") _Pragma("clang fp contract(off)")
#define RASR_EXACT_END _Pragma("float_control(pop)")
#elif defined(__GNUC__)
#define RASR_EXACT_BEGIN _Pragma("GCC push_options") _Pragma("GCC optimize(\"fp-contract=off\")")
#define RASR_EXACT_END _Pragma("GCC pop_options")
#elif defined(_MSC_VER)
#define RASR_EXACT_BEGIN __pragma(float_control(push)) __pragma(fp_contract(off))
#define RASR_EXACT_END __pragma(float_control(pop))
#else
#define RASR_EXACT_BEGIN
#define RASR_EXACT_END
#endif
