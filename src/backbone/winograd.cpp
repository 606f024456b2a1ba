// Winograd F(m x m, 3 x 3) convolutions on oneDNN matmuls (winograd.hpp).
#include "winograd.hpp"

#include <algorithm>
#include <cstring>
#include <map>
#include <mutex>
#include <type_traits>
#include <vector>

#include "item_threads.hpp"
#include "onednn_internal.hpp"
#include "rasr/error.hpp"

namespace rasr::backbone::winograd {
namespace {

using onednn::detail::cpu_engine;
using onednn::detail::guarded;

// Channels per vectorised block of the transforms (one AVX register of floats, two SSE ones).
constexpr int kLanes = 8;
// Tiles per chunk: large enough for efficient products, small enough that a chunk's transformed
// input and products stay in the last-level cache.
constexpr std::int64_t kMaxChunkTiles = 256;
constexpr std::int64_t kMinChunkTiles = 32;

// The 1-D transforms of F(m, 3) with the interpolation points 0, -1, 1, -2, 2 (m = 4) or 0, -1, 1
// (m = 2), and infinity (Lavin & Gray 2016). in: alpha = m + 2 values `is` apart, per lane; out:
// written `os` apart. Grouped as (a +- b) pairs to keep the rounding error small.
template <int M, int L>
inline void input_1d(const float* d, std::ptrdiff_t is, float* r, std::ptrdiff_t os) {
  for (int v = 0; v < L; ++v) {
    if constexpr (M == 4) {
      const float d0 = d[v], d1 = d[is + v], d2 = d[2 * is + v], d3 = d[3 * is + v], d4 = d[4 * is + v],
                  d5 = d[5 * is + v];
      r[v] = 4.0f * d0 - 5.0f * d2 + d4;
      r[os + v] = (d3 + d4) - 4.0f * (d1 + d2);
      r[2 * os + v] = (d4 - d3) + 4.0f * (d1 - d2);
      r[3 * os + v] = (d4 - d2) + 2.0f * (d3 - d1);
      r[4 * os + v] = (d4 - d2) - 2.0f * (d3 - d1);
      r[5 * os + v] = 4.0f * d1 - 5.0f * d3 + d5;
    } else {
      const float d0 = d[v], d1 = d[is + v], d2 = d[2 * is + v], d3 = d[3 * is + v];
      r[v] = d0 - d2;
      r[os + v] = d1 + d2;
      r[2 * os + v] = d2 - d1;
      r[3 * os + v] = d1 - d3;
    }
  }
}

template <int M, int L>
inline void output_1d(const float* m, std::ptrdiff_t is, float* r, std::ptrdiff_t os) {
  for (int v = 0; v < L; ++v) {
    if constexpr (M == 4) {
      const float m0 = m[v], m1 = m[is + v], m2 = m[2 * is + v], m3 = m[3 * is + v], m4 = m[4 * is + v],
                  m5 = m[5 * is + v];
      const float s12 = m1 + m2, d12 = m1 - m2, s34 = m3 + m4, d34 = m3 - m4;
      r[v] = m0 + s12 + s34;
      r[os + v] = d12 + 2.0f * d34;
      r[2 * os + v] = s12 + 4.0f * s34;
      r[3 * os + v] = d12 + 8.0f * d34 + m5;
    } else {
      const float m0 = m[v], m1 = m[is + v], m2 = m[2 * is + v], m3 = m[3 * is + v];
      r[v] = m0 + m1 + m2;
      r[os + v] = m1 - m2 - m3;
    }
  }
}

// G of F(m, 3): the weight transform, alpha x 3, applied once per layer in double.
void weight_matrix(int m, double (&g)[6][3]) {
  static const double f4[6][3] = {{1.0 / 4, 0, 0},
                                  {-1.0 / 6, -1.0 / 6, -1.0 / 6},
                                  {-1.0 / 6, 1.0 / 6, -1.0 / 6},
                                  {1.0 / 24, 1.0 / 12, 1.0 / 6},
                                  {1.0 / 24, -1.0 / 12, 1.0 / 6},
                                  {0, 0, 1}};
  static const double f2[4][3] = {{1, 0, 0}, {0.5, 0.5, 0.5}, {0.5, -0.5, 0.5}, {0, 0, 1}};
  for (int i = 0; i < m + 2; ++i)
    for (int j = 0; j < 3; ++j) g[i][j] = m == 4 ? f4[i][j] : f2[i][j];
}

// How an image of height x width is cut: tiles in row-major order, chunks of chunk_tiles
// consecutive tiles (the last one padded). An even number of chunks once there are enough tiles,
// so that two threads share an image evenly; it depends on the image's size only.
struct Plan {
  std::int64_t tiles_h = 0, tiles_w = 0, tiles = 0, chunks = 0, chunk_tiles = 0;
};

Plan plan_for(std::int64_t height, std::int64_t width, int m) {
  Plan p;
  p.tiles_h = (height + m - 1) / m;
  p.tiles_w = (width + m - 1) / m;
  p.tiles = p.tiles_h * p.tiles_w;
  p.chunks = p.tiles < 2 * kMinChunkTiles ? 1 : 2 * ((p.tiles + 2 * kMaxChunkTiles - 1) / (2 * kMaxChunkTiles));
  p.chunk_tiles = ((p.tiles + p.chunks - 1) / p.chunks + 7) / 8 * 8;
  return p;
}

// A thread's transformed input (alpha^2, chunk_tiles, in) and products (alpha^2, chunk_tiles,
// out), kept between calls: the OpenMP threads persist, and so do their buffers.
struct Scratch {
  std::vector<float> input, products;
};
Scratch& thread_scratch() {
  thread_local Scratch scratch;
  return scratch;
}

}  // namespace

struct Conv3x3::State {
  std::int64_t out = 0, in = 0;
  int m = 4;
  std::vector<float> bias;  // `out` values, zeros without a bias
  std::mutex mutex;
  onednn::detail::LayoutCache weights;  // (alpha^2, in, out)
  std::map<std::int64_t, std::shared_ptr<const onednn::detail::PreparedMatmul>> by_chunk;

  int alpha() const { return m + 2; }

  // The batched product for chunks of `tiles` tiles, created on the calling thread (whose
  // OpenMP count is then 1, so oneDNN blocks it for one thread whatever the caller's count).
  std::shared_ptr<const onednn::detail::PreparedMatmul> prepare(std::int64_t tiles) {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = by_chunk.find(tiles); it != by_chunk.end()) return it->second;
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;
    const std::int64_t planes = alpha() * alpha();
    auto p = std::make_shared<const onednn::detail::PreparedMatmul>(
        dnnl::memory::desc({planes, tiles, in}, dt::f32, tag::abc),
        dnnl::memory::desc({planes, in, out}, dt::f32, tag::any), dnnl::memory(),
        dnnl::memory::desc({planes, tiles, out}, dt::f32, tag::abc), onednn::detail::user_scratchpad(), weights);
    by_chunk.emplace(tiles, p);
    return p;
  }
};

Conv3x3::Conv3x3(const float* weight, const float* bias, std::int64_t out, std::int64_t in, int tile)
    : state_(std::make_shared<State>()) {
  if (tile != 2 && tile != 4) throw InvalidArgument(fmt::format("winograd::Conv3x3: tile {} (expected 2 or 4)", tile));
  if (out <= 0 || in <= 0) throw InvalidArgument(fmt::format("winograd::Conv3x3: {} -> {} channels", in, out));
  State& s = *state_;
  s.out = out;
  s.in = in;
  s.m = tile;
  s.bias.assign(static_cast<std::size_t>(out), 0.0f);
  if (bias) std::copy(bias, bias + out, s.bias.begin());
  guarded("Winograd weights", [&] {
    const int a = s.alpha();
    double g[6][3];
    weight_matrix(tile, g);
    dnnl::memory plain(dnnl::memory::desc({a * a, in, out}, dnnl::memory::data_type::f32,
                                          dnnl::memory::format_tag::abc),
                       cpu_engine());
    float* u = static_cast<float*>(plain.get_data_handle());
    for (std::int64_t o = 0; o < out; ++o)
      for (std::int64_t i = 0; i < in; ++i) {
        const float* w = weight + (o * in + i) * 9;
        double gw[6][3];  // G w
        for (int r = 0; r < a; ++r)
          for (int c = 0; c < 3; ++c) gw[r][c] = g[r][0] * w[c] + g[r][1] * w[3 + c] + g[r][2] * w[6 + c];
        for (int r = 0; r < a; ++r)
          for (int c = 0; c < a; ++c)
            u[((r * a + c) * in + i) * out + o] =
                static_cast<float>(gw[r][0] * g[c][0] + gw[r][1] * g[c][1] + gw[r][2] * g[c][2]);
      }
    s.weights = onednn::detail::LayoutCache(plain);
  });
}

std::int64_t Conv3x3::in() const noexcept { return state_ ? state_->in : 0; }
std::int64_t Conv3x3::out() const noexcept { return state_ ? state_->out : 0; }
int Conv3x3::tile() const noexcept { return state_ ? state_->m : 0; }

namespace {

// One chunk of one image: input transform, products, output transform.
template <int M>
void run_chunk(const Conv3x3& conv, const float* x, std::int64_t height, std::int64_t width, float* y,
               bool relu_input, const Epilogue& epilogue, const Plan& plan, std::int64_t chunk,
               const float* bias, const onednn::detail::PreparedMatmul& product) {
  constexpr int A = M + 2;
  const std::int64_t in = conv.in(), out = conv.out(), T = plan.chunk_tiles;
  const std::int64_t first = chunk * T, count = std::min(T, plan.tiles - first);
  Scratch& s = thread_scratch();
  const auto in_size = static_cast<std::size_t>(A * A * T * in);
  const auto out_size = static_cast<std::size_t>(A * A * T * out);
  if (s.input.size() < in_size) s.input.resize(in_size);
  if (s.products.size() < out_size) s.products.resize(out_size);
  float* V = s.input.data();
  float* P = s.products.data();
  const std::ptrdiff_t in_plane = T * in, out_plane = T * out;

  // Input transform, kLanes channels at a time, then one at a time for the rest.
  auto transform_in = [&](auto lanes, std::int64_t t, std::int64_t c0) {
    constexpr int L = decltype(lanes)::value;
    const std::int64_t ty = (first + t) / plan.tiles_w, tx = (first + t) % plan.tiles_w;
    alignas(32) float d[A][A][L], cols[A][A][L];
    for (int r = 0; r < A; ++r) {
      const std::int64_t py = ty * M - 1 + r;
      for (int c = 0; c < A; ++c) {
        const std::int64_t px = tx * M - 1 + c;
        if (py < 0 || py >= height || px < 0 || px >= width) {
          for (int v = 0; v < L; ++v) d[r][c][v] = 0.0f;
          continue;
        }
        const float* src = x + (py * width + px) * in + c0;
        if (relu_input)
          for (int v = 0; v < L; ++v) d[r][c][v] = std::max(src[v], 0.0f);
        else
          for (int v = 0; v < L; ++v) d[r][c][v] = src[v];
      }
    }
    for (int c = 0; c < A; ++c) input_1d<M, L>(&d[0][c][0], A * L, &cols[0][c][0], A * L);  // B^T d
    for (int r = 0; r < A; ++r)  // (B^T d) B, straight into plane r * A + c
      input_1d<M, L>(&cols[r][0][0], L, V + r * A * in_plane + t * in + c0, in_plane);
  };
  for (std::int64_t t = 0; t < count; ++t) {
    std::int64_t c0 = 0;
    for (; c0 + kLanes <= in; c0 += kLanes) transform_in(std::integral_constant<int, kLanes>(), t, c0);
    for (; c0 < in; ++c0) transform_in(std::integral_constant<int, 1>(), t, c0);
  }
  // The padding tiles of the last chunk: zeros, so the products see finite values only.
  for (int plane = 0; plane < A * A; ++plane)
    std::memset(V + plane * in_plane + count * in, 0, sizeof(float) * static_cast<std::size_t>((T - count) * in));

  product(V, P);

  auto transform_out = [&](auto lanes, std::int64_t t, std::int64_t o0) {
    constexpr int L = decltype(lanes)::value;
    const std::int64_t ty = (first + t) / plan.tiles_w, tx = (first + t) % plan.tiles_w;
    alignas(32) float rows[M][A][L], o[M][M][L];
    for (int c = 0; c < A; ++c)  // A^T P, reading plane r * A + c
      output_1d<M, L>(P + c * out_plane + t * out + o0, A * out_plane, &rows[0][c][0], A * L);
    for (int r = 0; r < M; ++r) output_1d<M, L>(&rows[r][0][0], L, &o[r][0][0], L);  // (A^T P) A
    for (int r = 0; r < M; ++r) {
      const std::int64_t py = ty * M + r;
      if (py >= height) break;
      for (int c = 0; c < M; ++c) {
        const std::int64_t px = tx * M + c;
        if (px >= width) break;
        const std::int64_t at = (py * width + px) * out + o0;
        float* dst = y + at;
        for (int v = 0; v < L; ++v) {
          float value = o[r][c][v] + bias[o0 + v];
          if (epilogue.residual) value += epilogue.residual[at + v];
          dst[v] = epilogue.relu ? std::max(value, 0.0f) : value;
        }
      }
    }
  };
  for (std::int64_t t = 0; t < count; ++t) {
    std::int64_t o0 = 0;
    for (; o0 + kLanes <= out; o0 += kLanes) transform_out(std::integral_constant<int, kLanes>(), t, o0);
    for (; o0 < out; ++o0) transform_out(std::integral_constant<int, 1>(), t, o0);
  }
}

}  // namespace

void Conv3x3::prepare(std::int64_t height, std::int64_t width) const {
  if (!state_) throw InvalidArgument("winograd::Conv3x3: prepare on an empty convolution");
  const Plan plan = plan_for(height, width, state_->m);
  guarded("Winograd product", [&] { state_->prepare(plan.chunk_tiles); });
}

void Conv3x3::operator()(const float* x, std::int64_t batch, std::int64_t height, std::int64_t width, float* y,
                         bool relu_input, const Epilogue& epilogue) const {
  if (!state_) throw InvalidArgument("winograd::Conv3x3: called on an empty convolution");
  if (batch <= 0 || height <= 0 || width <= 0)
    throw InvalidArgument(fmt::format("winograd::Conv3x3: batch {}, {}x{} image", batch, height, width));
  State& s = *state_;
  const Plan plan = plan_for(height, width, s.m);
  const std::int64_t in_image = height * width * s.in, out_image = height * width * s.out;
  // Each chunk and its products on one thread, blocked for one thread: the bits then do not
  // depend on how many threads share the layer.
  ::rasr::backbone::detail::for_each_item_alone(
      batch * plan.chunks,
      [&] {
        std::shared_ptr<const onednn::detail::PreparedMatmul> p;
        guarded("Winograd product", [&] { p = s.prepare(plan.chunk_tiles); });
        return p;
      },
      [&](const std::shared_ptr<const onednn::detail::PreparedMatmul>& p, std::int64_t item) {
        const std::int64_t b = item / plan.chunks, chunk = item % plan.chunks;
        Epilogue e = epilogue;
        if (e.residual) e.residual += b * out_image;
        guarded("Winograd convolution", [&] {
          auto run = s.m == 4 ? run_chunk<4> : run_chunk<2>;
          run(*this, x + b * in_image, height, width, y + b * out_image, relu_input, e, plan, chunk, s.bias.data(), *p);
        });
      });
}

}  // namespace rasr::backbone::winograd
