// The heads' AVX2/FMA kernel (rasr/heads_kernel.hpp) on its own: the GEMM tile against a plain
// scalar product in double, exp8/erf8 against std::exp/std::erf with stated bounds, and the
// activations' tails. Skipped (with a warning) on a CPU without AVX2/FMA.
#include <catch2/catch.hpp>

#include <cfloat>
#include <cmath>
#include <random>
#include <vector>

#include "rasr/heads_kernel.hpp"

using rasr::heads::Index;
namespace detail = rasr::heads::detail;

TEST_CASE("heads kernel: forcing Eigen is honoured, automatic follows the CPU") {
  rasr::heads::set_kernel(rasr::heads::Kernel::eigen);
  CHECK(rasr::heads::active_kernel() == rasr::heads::Kernel::eigen);
  rasr::heads::set_kernel(rasr::heads::Kernel::automatic);
  CHECK(rasr::heads::active_kernel() ==
        (detail::cpu_has_avx2_fma() ? rasr::heads::Kernel::avx2_fma : rasr::heads::Kernel::eigen));
  CHECK(std::string(rasr::heads::kernel_name(rasr::heads::Kernel::avx2_fma)) == "avx2_fma");
}

TEST_CASE("heads kernel: the report names the code that runs, and why Eigen's") {
  rasr::heads::set_kernel(rasr::heads::Kernel::automatic);
  CHECK(rasr::heads::kernel_report() ==
        (detail::cpu_has_avx2_fma() ? "avx2_fma" : "eigen (portable: no AVX2/FMA on this CPU)"));
  rasr::heads::set_kernel(rasr::heads::Kernel::eigen);
  CHECK(rasr::heads::kernel_report() ==
        (detail::cpu_has_avx2_fma() ? "eigen (set_kernel)" : "eigen (portable: no AVX2/FMA on this CPU)"));
  rasr::heads::set_kernel(rasr::heads::Kernel::automatic);
}

#ifdef RASR_HEADS_FMA_KERNEL

namespace {

struct Exp8 {
  __attribute__((target("avx2,fma"))) __m256 operator()(__m256 x) const { return detail::exp8(x); }
};
struct Erf8 {
  __attribute__((target("avx2,fma"))) __m256 operator()(__m256 x) const { return detail::erf8(x); }
};
__attribute__((target("avx2,fma"))) void exp_all(float* v, Index n) { detail::map8(v, n, Exp8{}); }
__attribute__((target("avx2,fma"))) void erf_all(float* v, Index n) { detail::map8(v, n, Erf8{}); }

bool kernel_available() {
  if (!detail::cpu_has_avx2_fma()) WARN("no AVX2/FMA on this CPU: kernel not tested");
  return detail::cpu_has_avx2_fma();
}

std::vector<float> random_floats(std::size_t n, std::mt19937& rng, float scale) {
  std::uniform_real_distribution<float> u(-scale, scale);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

}  // namespace

TEST_CASE("heads kernel: the GEMM tile equals a scalar x W^T + b for every row tail and panel tail") {
  if (!kernel_available()) return;
  std::mt19937 rng(13);
  // rows 1..13 cover the 6-row tile and every tail (1..5); out 1, 16, 17, 40 cover a partial
  // panel, one whole panel and several panels; in 1 and 37 an odd inner length.
  for (Index rows : {1, 2, 3, 4, 5, 6, 7, 11, 12, 13}) {
    for (Index in : {1, 37}) {
      for (Index out : {1, 16, 17, 40}) {
        const Index ldx = in + 3, ldy = out + 5;  // strides wider than the data
        const auto x = random_floats(static_cast<std::size_t>(rows * ldx), rng, 2.0f);
        const auto w = random_floats(static_cast<std::size_t>(out * in), rng, 1.0f);  // (out, in) row-major
        const auto b = random_floats(static_cast<std::size_t>(out), rng, 1.0f);
        std::vector<float> packed, packed_bias;
        detail::pack_panels(w.data(), b.data(), in, out, packed, packed_bias);
        std::vector<float> y(static_cast<std::size_t>(rows * ldy), -777.0f);
        detail::fma_gemm_bias(x.data(), rows, ldx, packed.data(), packed_bias.data(), in, out, y.data(), ldy);
        for (Index r = 0; r < rows; ++r) {
          for (Index j = 0; j < ldy; ++j) {
            const float got = y[static_cast<std::size_t>(r * ldy + j)];
            if (j >= out) {
              INFO("row " << r << " column " << j << " beyond out " << out);
              CHECK(got == -777.0f);  // nothing written past the layer's outputs
              continue;
            }
            double ref = b[static_cast<std::size_t>(j)], magnitude = std::fabs(ref);
            for (Index k = 0; k < in; ++k) {
              const double term = double(x[static_cast<std::size_t>(r * ldx + k)]) * w[static_cast<std::size_t>(j * in + k)];
              ref += term;
              magnitude += std::fabs(term);
            }
            // Float accumulation of in + 1 terms: at most (in + 1) roundings of the running sum.
            INFO("rows " << rows << " in " << in << " out " << out << " at (" << r << ", " << j << ")");
            CHECK(std::fabs(got - ref) <= (in + 1) * FLT_EPSILON * magnitude + 1e-30);
          }
        }
      }
    }
  }
}

TEST_CASE("heads kernel: exp8 is within 2 ulp of std::exp over the unclamped range") {
  if (!kernel_available()) return;
  std::vector<float> x;
  for (float v = -87.0f; v <= 88.0f; v += 0.00731f) x.push_back(v);
  x.push_back(0.0f);
  auto y = x;
  exp_all(y.data(), static_cast<Index>(y.size()));
  double worst = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double ref = std::exp(double(x[i]));
    worst = std::max(worst, std::fabs(y[i] - ref) / ref);
  }
  INFO("worst relative error " << worst);
  CHECK(worst <= 2 * FLT_EPSILON);
  float one = 0.0f;
  exp_all(&one, 1);
  CHECK(one == 1.0f);
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
// The attention softmax's AVX-512 exp (rasr/detail/avx2_exp.hpp), 16 lanes per call.
__attribute__((target("avx512f"))) void exp16_all(float* v, std::size_t n) {
  for (std::size_t i = 0; i + 16 <= n; i += 16) _mm512_storeu_ps(v + i, rasr::detail::exp16(_mm512_loadu_ps(v + i)));
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

TEST_CASE("heads kernel: exp16 (AVX-512) gives exp8's values, clamped range included") {
  __builtin_cpu_init();
  if (!kernel_available() || !__builtin_cpu_supports("avx512f")) {
    WARN("no AVX-512F on this CPU: exp16 is not run here");
    return;
  }
  std::vector<float> x;
  for (float v = -100.0f; v <= 100.0f; v += 0.00731f) x.push_back(v);
  x.resize(x.size() / 16 * 16);
  auto by8 = x, by16 = x;
  exp_all(by8.data(), static_cast<Index>(by8.size()));
  exp16_all(by16.data(), by16.size());
  CHECK(by16 == by8);  // VSCALEFPS applies 2^n exactly, as exp8's exponent bits do
}

TEST_CASE("heads kernel: erf8 is within 4e-7 of std::erf, and saturates beyond |x| = 4") {
  if (!kernel_available()) return;
  std::vector<float> x;
  for (float v = -6.0f; v <= 6.0f; v += 0.000917f) x.push_back(v);
  auto y = x;
  erf_all(y.data(), static_cast<Index>(y.size()));
  double worst = 0;
  for (std::size_t i = 0; i < x.size(); ++i) worst = std::max(worst, std::fabs(y[i] - std::erf(double(x[i]))));
  INFO("worst absolute error " << worst);
  CHECK(worst <= 4e-7);
}

TEST_CASE("heads kernel: SiLU and exact GELU match their scalar forms, tails included") {
  if (!kernel_available()) return;
  std::mt19937 rng(5);
  for (Index n : {1, 7, 8, 9, 23}) {  // not a multiple of 8: the padded tail
    const auto x = random_floats(static_cast<std::size_t>(n), rng, 6.0f);
    auto silu = x, gelu = x;
    detail::silu8(silu.data(), n);
    detail::gelu8(gelu.data(), n);
    for (Index i = 0; i < n; ++i) {
      const double v = x[static_cast<std::size_t>(i)];
      INFO("n " << n << " x " << v);
      CHECK(silu[static_cast<std::size_t>(i)] == Approx(v / (1 + std::exp(-v))).margin(1e-6).epsilon(1e-6));
      CHECK(gelu[static_cast<std::size_t>(i)] ==
            Approx(0.5 * v * (1 + std::erf(v / std::sqrt(2.0)))).margin(2e-6).epsilon(1e-6));
    }
  }
}

#endif
