// The backbone's process-wide runtime: the opt-in allocator tuning, the precision check, LibTorch's,
// OpenMP's and OpenBLAS's thread counts (set_threads, ThreadScope), and the matmul rates and
// build configuration a benchmark reports. The layers themselves: layers.hpp; the model: mast3r.cpp.
#include "runtime.hpp"

#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <dlfcn.h>
#include <malloc.h>
#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <string>
#include <thread>

#include <fmt/format.h>

#include "layers.hpp"
#include "winograd.hpp"
#include "rasr/clock.hpp"
#include "rasr/backbone/probes.hpp"
#include "rasr/dependency_error.hpp"
#include "rasr/error.hpp"
#include "rasr/parallel.hpp"

namespace rasr::backbone {
namespace {

using at::Tensor;

}  // namespace

// Freed large buffers stay in the heap: otherwise every op maps fresh pages and pays a page
// fault per 4 KiB on first touch, which costs more than the arithmetic of the cheap ops.
bool keep_freed_memory() {
  static const bool tuned = [] {
    const char* keep = std::getenv("RASR_KEEP_MALLOC");
    if (keep && *keep && std::string(keep) != "0") return false;
    mallopt(M_MMAP_MAX, 0);
    // Above a pair's activations (about 1.1 GB in fp32 at 512 x 384): a pair that frees them all
    // must not hand them back, or the next one faults them in again.
    mallopt(M_TRIM_THRESHOLD, std::numeric_limits<int>::max());
    mallopt(M_TOP_PAD, 64 << 20);
    // The heap's next 1.5 GiB, reserved (not touched: no memory is used until it is) and asked
    // for huge pages, so that the first pair's activations fault in 2 MiB pages, not 4 KiB ones
    // (~300k faults, a second and more of system time). Where THP is off, nothing changes.
    constexpr std::size_t kReserve = std::size_t(3) << 29, kHuge = std::size_t(2) << 20;
    if (void* block = std::malloc(kReserve)) {
      const auto begin = (reinterpret_cast<std::uintptr_t>(block) + kHuge - 1) / kHuge * kHuge;
      const auto end = (reinterpret_cast<std::uintptr_t>(block) + kReserve) / kHuge * kHuge;
      if (end > begin) (void)madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
      std::free(block);
    }
    return true;
  }();
  return tuned;
}

namespace detail {

// bf16 only where it runs natively: the CPU's instructions and LibTorch's oneDNN.
void check_dpt_winograd_tile(int tile) { (void)dpt_conv_name(tile); }

void check_precision(Precision precision) {
  require_precision(precision);
  if (precision == Precision::bf16 && !at::hasMKLDNN())
    throw ConfigError("precision bf16 needs LibTorch built with MKL-DNN (oneDNN); this one is not: use fp32");
}

void prepare_runtime() {
  // No allocator tuning here (keep_freed_memory() is the caller's choice), and no thread count:
  // the calls' own ThreadScope decides (rasr::Navigator, extract),
  // and a process's global setting stays its owner's (set_threads, OMP_NUM_THREADS).
}

}  // namespace detail

void set_threads(int n) {
  if (n <= 0) n = static_cast<int>(rasr::available_cpus());
  at::set_num_threads(n);
  // OpenBLAS (the few LibTorch ops that still reach BLAS) keeps its own pool; give it the same count.
  using SetThreads = void (*)(int);
  if (auto set_blas = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set_blas(n);
}

int threads() { return at::get_num_threads(); }

namespace {
// libgomp's per-thread setter, found in the process (LibTorch and oneDNN link libgomp); absent in
// a non-OpenMP LibTorch, where ThreadScope does nothing.
using OmpSet = void (*)(int);
OmpSet omp_set() {
  static const OmpSet set = reinterpret_cast<OmpSet>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"));
  return set;
}

// OpenBLAS (the few LibTorch ops that still reach BLAS, e.g. convolutions) has one count per
// process: no per-thread setting exists in OpenBLAS 0.3.21.
using BlasGet = int (*)();
BlasGet blas_get() {
  static const BlasGet get = reinterpret_cast<BlasGet>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  return get;
}
OmpSet blas_set() {
  static const OmpSet set = reinterpret_cast<OmpSet>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  return set;
}
}  // namespace

ThreadScope::ThreadScope(int n) {
  const int count = n > 0 ? n : static_cast<int>(rasr::available_cpus());
  if (blas_get() && blas_set()) {
    previous_blas_ = blas_get()();
    if (previous_blas_ != count) blas_set()(count);
  }
  if (!omp_set()) return;
  // First: at::get_num_threads() runs LibTorch's once-per-thread set-up, which would otherwise
  // reset this thread's count at its first parallel op, after ours.
  previous_ = at::get_num_threads();
  omp_set()(count);
}

ThreadScope::~ThreadScope() {
  if (omp_set() && previous_ > 0) omp_set()(previous_);
  if (blas_set() && previous_blas_ > 0 && blas_get()() != previous_blas_) blas_set()(previous_blas_);
}

namespace {

// The best wall time of `repeats` calls of op, after one warm-up call.
template <class Op>
double best_seconds(const Op& op, int repeats) {
  op();
  double best = 1e30;
  for (int i = 0; i < std::max(1, repeats); ++i) {
    const auto t0 = Clock::now();
    op();
    best = std::min(best, seconds_since(t0));
  }
  return best;
}

}  // namespace

MatmulRates measure_matmul_gflops(int n, int repeats) try {
  detail::prepare_runtime();
  c10::InferenceMode guard;
  const Tensor a = at::randn({n, n}), b = at::randn({n, n});
  const auto best_rate = [&](const auto& op) {
    return 2.0 * n * static_cast<double>(n) * n / best_seconds(op, repeats) * 1e-9;
  };
  MatmulRates rates;
  Tensor c = at::mm(a, b);
  rates.blas = best_rate([&] { at::mm_out(c, a, b); });
  if (at::hasMKLDNN()) {
    layers::Linear product;
    product.set(b.t(), Tensor());
    rates.onednn = best_rate([&] { product(a); });
  }
  return rates;
} catch (...) {
  rethrow_as_error(fmt::format("backbone::measure_matmul_gflops({})", n));
}

std::vector<ConvProbe> measure_dpt_convolutions(const Mast3rConfig& config, int height, int width, int tile,
                                                int repeats) try {
  detail::check_dpt_winograd_tile(tile);
  if (tile == 0) throw InvalidArgument("backbone::measure_dpt_convolutions: tile 0 (no Winograd to compare)");
  detail::prepare_runtime();
  c10::InferenceMode guard;
  std::vector<ConvProbe> probes = probe_dpt_convolutions(config, height, width);
  at::Generator generator = at::detail::createCPUGenerator(0);
  for (ConvProbe& c : probes) {
    // The layout the model convolves in: channels-last, as the DPT's maps are.
    const Tensor x = at::empty({1, c.in, c.height, c.width})
                         .uniform_(-1, 1, generator)
                         .contiguous(at::MemoryFormat::ChannelsLast);
    const Tensor w = at::empty({c.out, c.in, 3, 3}).uniform_(-1, 1, generator) / std::sqrt(9.0 * c.in);
    const Tensor b = at::empty({c.out}).uniform_(-1, 1, generator);
    Tensor direct;
    c.direct_seconds = best_seconds([&] { direct = at::conv2d(x, w, b, 1, 1); }, repeats);
    const winograd::Conv3x3 fast(w.data_ptr<float>(), b.data_ptr<float>(), c.out, c.in, tile);
    const Tensor y = at::empty_like(direct, direct.options().memory_format(at::MemoryFormat::ChannelsLast));
    c.winograd_seconds =
        best_seconds([&] { fast(x.data_ptr<float>(), 1, c.height, c.width, y.data_ptr<float>()); }, repeats);
    c.max_relative_difference = ((y - direct).abs().max() / direct.abs().max()).item<double>();
    if (tile == 4) {
      const onednn::WinogradConv3x3 theirs(w.data_ptr<float>(), b.data_ptr<float>(), c.out, c.in);
      if (theirs.available(1, c.height, c.width)) {
        c.onednn_seconds = best_seconds(
            [&] { theirs(x.data_ptr<float>(), 1, c.height, c.width, y.data_ptr<float>(), nullptr, false); }, repeats);
        c.onednn_max_relative_difference = ((y - direct).abs().max() / direct.abs().max()).item<double>();
      }
    }
  }
  return probes;
} catch (...) {
  rethrow_as_error(fmt::format("backbone::measure_dpt_convolutions: {}x{}, tile {}", height, width, tile));
}

bool banded_upsample_matches_libtorch(int channels, int height, int width, int band_rows) try {
  if (channels <= 0 || height <= 0 || width <= 0 || band_rows <= 0)
    throw InvalidArgument(fmt::format("backbone::banded_upsample_matches_libtorch: {} channels, {}x{}, bands of {} rows",
                                      channels, height, width, band_rows));
  c10::InferenceMode guard;
  return layers::banded_upsample_exact(channels, height, width, band_rows);
} catch (...) {
  rethrow_as_error(fmt::format("backbone::banded_upsample_matches_libtorch: {}x{}", height, width));
}

std::vector<AttentionProbe> measure_attention(const Mast3rConfig& config, int height, int width,
                                              Precision precision, int repeats) try {
  require_precision(precision);
  const std::int64_t nh = height / config.patch_size, nw = width / config.patch_size, tokens = nh * nw;
  const bool bf16 = precision == Precision::bf16;
  const onednn::Type type = bf16 ? onednn::Type::bf16 : onednn::Type::f32;
  struct Shape {
    const char* what;
    std::int64_t dim, heads;
    bool self;  // q, k, v side by side from the qkv product; cross-attention has its own k and v
  };
  std::vector<AttentionProbe> probes;
  at::Generator generator = at::detail::createCPUGenerator(0);
  for (const Shape& s : {Shape{"encoder self", config.enc_embed_dim, config.enc_num_heads, true},
                         Shape{"decoder self", config.dec_embed_dim, config.dec_num_heads, true},
                         Shape{"decoder cross", config.dec_embed_dim, config.dec_num_heads, false}}) {
    const std::int64_t hd = s.dim / s.heads;
    const layers::Rope rope(nh, nw, hd, config.rope_freq);
    const bool self = s.self;
    const Tensor qkv = at::empty({1, tokens, 3 * s.dim}).uniform_(-2, 2, generator).to(bf16 ? at::kBFloat16 : at::kFloat);
    const Tensor q = qkv.narrow(2, 0, s.dim), k = qkv.narrow(2, s.dim, s.dim), v = qkv.narrow(2, 2 * s.dim, s.dim);
    const Tensor kc = self ? k : k.contiguous(), vc = self ? v : v.contiguous();
    auto heads = [&](const Tensor& t) {
      return attention::Heads{t.data_ptr(), t.stride(0), t.stride(1), hd};
    };
    Tensor ours = at::empty({1, tokens, s.dim}, q.options()), theirs = at::empty_like(ours);
    auto run = [&](Tensor& out, attention::Products products) {
      attention::attend(heads(q), heads(kc), heads(vc), {1, s.heads, tokens, tokens, hd}, rope.tables(), type,
                        out.data_ptr(), products);
    };
    AttentionProbe p;
    p.what = s.what;
    p.heads = static_cast<int>(s.heads);
    p.queries = p.keys = static_cast<int>(tokens);
    p.head_dim = static_cast<int>(hd);
    p.gflop = 4.0 * static_cast<double>(tokens * tokens) * static_cast<double>(s.dim) * 1e-9;
    p.kernel = attention::products_kernel(type, hd);
    p.seconds = best_seconds([&] { run(ours, attention::Products::fastest); }, repeats);
    p.onednn_seconds = best_seconds([&] { run(theirs, attention::Products::onednn); }, repeats);
    p.max_abs_difference = (ours.to(at::kFloat) - theirs.to(at::kFloat)).abs().max().item<double>();
    probes.push_back(p);
  }
  return probes;
} catch (...) {
  rethrow_as_error(fmt::format("backbone::measure_attention: {}x{}, {}", height, width, to_string(precision)));
}

std::vector<LinearProbe> measure_linears(const Mast3rConfig& c, int height, int width, double cold_bytes,
                                         int repeats) try {
  const std::int64_t rows = static_cast<std::int64_t>(height / c.patch_size) * (width / c.patch_size);
  const int local_out = (c.local_feat_dim + (c.two_confs ? 1 : 0)) * c.patch_size * c.patch_size;
  struct Shape {
    const char* what;
    int in, out;
    const char* post;
  };
  const int e = c.enc_embed_dim, d = c.dec_embed_dim;
  const Shape shapes[] = {
      {"encoder qkv", e, 3 * e, ""},          {"encoder proj", e, e, ""},
      {"encoder fc1", e, c.enc_mlp_dim, "gelu"}, {"encoder fc2", c.enc_mlp_dim, e, "sum"},
      {"decoder qkv", d, 3 * d, ""},          {"decoder proj", d, d, ""},
      {"decoder fc1", d, c.dec_mlp_dim, "gelu"}, {"decoder fc2", c.dec_mlp_dim, d, "sum"},
      {"local fc1", e + d, c.local_hidden_dim, "gelu"}, {"local fc2", c.local_hidden_dim, local_out, ""},
  };
  at::Generator generator = at::detail::createCPUGenerator(0);
  std::vector<LinearProbe> probes;
  for (const Shape& s : shapes) {
    const bool gelu = std::string(s.post) == "gelu", sum = std::string(s.post) == "sum";
    const Tensor w = at::empty({s.out, s.in}).uniform_(-1, 1, generator) / std::sqrt(static_cast<double>(s.in));
    const Tensor b = at::zeros({s.out});
    const Tensor x = at::empty({rows, s.in}).uniform_(-1, 1, generator);
    Tensor acc = at::zeros({rows, s.out});
    const double bytes = 4.0 * s.in * s.out;
    const int count = static_cast<int>(std::clamp(cold_bytes / bytes, 2.0, 4096.0));
    // Each layer packs the same values into memory of its own.
    std::vector<layers::Linear> set(static_cast<std::size_t>(count));
    for (auto& layer : set) layer.set(w, b, gelu);
    const auto run = [&](const layers::Linear& layer) {
      if (sum)
        layer.add_to(x, acc);
      else
        (void)layer(x);
    };
    const double flop = 2.0 * static_cast<double>(rows) * s.in * s.out;
    LinearProbe p;
    p.what = s.what;
    p.rows = static_cast<int>(rows);
    p.in = s.in;
    p.out = s.out;
    p.post = s.post;
    p.cold_layers = count;
    p.hot_gflops = flop / best_seconds([&] { run(set.front()); }, std::max(repeats, 5)) * 1e-9;
    p.cold_gflops = count * flop / best_seconds([&] { for (const auto& layer : set) run(layer); }, repeats) * 1e-9;
    probes.push_back(p);
  }
  return probes;
} catch (...) {
  rethrow_as_error(fmt::format("backbone::measure_linears: {}x{}", height, width));
}

std::string torch_config() { return at::show_config(); }

}  // namespace rasr::backbone
