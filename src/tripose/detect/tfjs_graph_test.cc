// The TensorFlow.js loader: each op against values worked out here by hand
// or by plain loops (not by the LibTorch calls the loader makes), the
// weights' decoding, the errors a broken model must give, and (when node,
// @tensorflow/tfjs and the vendored MoveNet models are present) the whole
// models against the reference runtime on the same inputs.
#include "tripose/detect/tfjs_graph.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <map>
#include <random>

#include "tripose/core/error.h"
#include "tripose/core/error_testing.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/npy.h"

namespace tripose::tfjs {
namespace {

#define EXPECT_TRIPOSE_ERROR(stmt, text)                                              \
  do {                                                                                \
    const std::string tripose_msg_ = ::tripose::testing::ErrorOf([&] { stmt; });     \
    EXPECT_NE(tripose_msg_.find(text), std::string::npos) << "message: " << tripose_msg_; \
  } while (0)

std::string B64(const std::string& s) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  int val = 0, bits = -6;
  for (unsigned char c : s) {
    val = (val << 8) + c;
    bits += 8;
    while (bits >= 0) {
      out.push_back(k[(val >> bits) & 0x3F]);
      bits -= 6;
    }
  }
  if (bits > -6) out.push_back(k[((val << 8) >> (bits + 8)) & 0x3F]);
  while (out.size() % 4) out.push_back('=');
  return out;
}

Json S(const std::string& s) { return {{"s", B64(s)}}; }
Json IList(std::vector<int64_t> v) {
  Json l = Json::array();
  for (int64_t x : v) l.push_back(std::to_string(x));
  return {{"list", {{"i", l}}}};
}
Json I(int64_t v) { return {{"i", std::to_string(v)}}; }
Json B(bool v) { return {{"b", v}}; }

torch::Tensor F(std::vector<float> v, std::vector<int64_t> shape) { return torch::tensor(v).reshape(shape); }
torch::Tensor Int(std::vector<int> v, std::vector<int64_t> shape) {
  return torch::tensor(v, torch::kInt).reshape(shape);
}
torch::Tensor Scalar(int v) { return torch::scalar_tensor(v, torch::kInt); }

std::vector<float> Vals(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}
std::vector<int64_t> Shape(const torch::Tensor& t) { return std::vector<int64_t>(t.sizes().begin(), t.sizes().end()); }

// TensorFlow's NHWC convolution with SAME/VALID padding, by loops.
std::vector<float> NaiveConv(const std::vector<float>& x, int H, int W, int C, const std::vector<float>& f, int kh,
                             int kw, int O, int s, bool same, bool depthwise, int M, int* oh, int* ow) {
  int pt = 0, pl = 0;
  if (same) {
    *oh = (H + s - 1) / s, *ow = (W + s - 1) / s;
    pt = std::max((*oh - 1) * s + kh - H, 0) / 2;
    pl = std::max((*ow - 1) * s + kw - W, 0) / 2;
  } else {
    *oh = (H - kh) / s + 1, *ow = (W - kw) / s + 1;
  }
  const int OC = depthwise ? C * M : O;
  std::vector<float> y(static_cast<size_t>(*oh * *ow * OC), 0.f);
  for (int i = 0; i < *oh; ++i)
    for (int j = 0; j < *ow; ++j)
      for (int o = 0; o < OC; ++o) {
        double acc = 0;
        for (int a = 0; a < kh; ++a)
          for (int b = 0; b < kw; ++b) {
            const int yy = i * s + a - pt, xx = j * s + b - pl;
            if (yy < 0 || yy >= H || xx < 0 || xx >= W) continue;
            if (depthwise) {
              const int c = o / M, m = o % M;
              acc += x[static_cast<size_t>((yy * W + xx) * C + c)] * f[static_cast<size_t>(((a * kw + b) * C + c) * M + m)];
            } else {
              for (int c = 0; c < C; ++c)
                acc += x[static_cast<size_t>((yy * W + xx) * C + c)] * f[static_cast<size_t>(((a * kw + b) * C + c) * O + o)];
            }
          }
        y[static_cast<size_t>((i * *ow + j) * OC + o)] = static_cast<float>(acc);
      }
  return y;
}

std::vector<float> Random(size_t n, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> v(n);
  for (float& x : v) x = u(g);
  return v;
}

void ExpectNear(const std::vector<float>& a, const std::vector<float>& b, float tol) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], tol) << "at " << i;
}

TEST(TfjsOps, Conv2DSameAndValidAgainstLoops) {
  for (int s : {1, 2}) {
    for (bool same : {true, false}) {
      const int H = 7, W = 6, C = 3, O = 4, kh = 3, kw = 3;
      const auto x = Random(H * W * C, 1), f = Random(kh * kw * C * O, 2);
      int oh = 0, ow = 0;
      const auto want = NaiveConv(x, H, W, C, f, kh, kw, O, s, same, false, 1, &oh, &ow);
      const Json attr = {{"strides", IList({1, s, s, 1})}, {"padding", S(same ? "SAME" : "VALID")},
                         {"data_format", S("NHWC")}};
      const auto y = RunOp("Conv2D", attr, {F(x, {1, H, W, C}), F(f, {kh, kw, C, O})});
      ASSERT_EQ(Shape(y[0]), (std::vector<int64_t>{1, oh, ow, O})) << "stride " << s << " same " << same;
      ExpectNear(Vals(y[0]), want, 1e-5f);
    }
  }
}

TEST(TfjsOps, Conv2DExplicitPaddingAgainstZeroPaddedInput) {
  // EXPLICIT: top 1, bottom 2, left 0, right 1, as a VALID conv of the input padded by hand.
  const int H = 4, W = 5, C = 2, O = 3, kh = 3, kw = 2;
  const auto x = Random(H * W * C, 7), f = Random(kh * kw * C * O, 8);
  const int PH = H + 3, PW = W + 1;
  std::vector<float> xp(static_cast<size_t>(PH * PW * C), 0.f);
  for (int i = 0; i < H; ++i)
    for (int j = 0; j < W; ++j)
      for (int c = 0; c < C; ++c) xp[static_cast<size_t>(((i + 1) * PW + j) * C + c)] = x[static_cast<size_t>((i * W + j) * C + c)];
  int oh = 0, ow = 0;
  const auto want = NaiveConv(xp, PH, PW, C, f, kh, kw, O, 1, false, false, 1, &oh, &ow);
  const Json attr = {{"padding", S("EXPLICIT")}, {"explicit_paddings", IList({0, 0, 1, 2, 0, 1, 0, 0})},
                     {"data_format", S("NHWC")}};
  const auto y = RunOp("Conv2D", attr, {F(x, {1, H, W, C}), F(f, {kh, kw, C, O})});
  ASSERT_EQ(Shape(y[0]), (std::vector<int64_t>{1, oh, ow, O}));
  ExpectNear(Vals(y[0]), want, 1e-5f);
  // A string attribute that is not base64 is an error, not garbage.
  EXPECT_THROW(RunOp("Conv2D", {{"padding", {{"s", "***"}}}}, {F(x, {1, H, W, C}), F(f, {kh, kw, C, O})}), Error);
}

TEST(TfjsOps, DepthwiseWithMultiplierAndFusedBiasRelu6) {
  const int H = 5, W = 8, C = 3, M = 2, kh = 3, kw = 3;
  const auto x = Random(H * W * C, 3), f = Random(kh * kw * C * M, 4);
  int oh = 0, ow = 0;
  auto want = NaiveConv(x, H, W, C, f, kh, kw, 0, 2, true, true, M, &oh, &ow);
  const Json attr = {{"strides", IList({1, 2, 2, 1})}, {"padding", S("SAME")}};
  auto y = RunOp("DepthwiseConv2dNative", attr, {F(x, {1, H, W, C}), F(f, {kh, kw, C, M})});
  ASSERT_EQ(Shape(y[0]), (std::vector<int64_t>{1, oh, ow, C * M}));
  ExpectNear(Vals(y[0]), want, 1e-5f);
  // Fused: + bias per output channel, then Relu6.
  std::vector<float> bias = {0.5f, -0.5f, 5.5f, 0.f, 1.f, -2.f};
  Json fused = attr;
  fused["fused_ops"] = {{"list", {{"s", {B64("BiasAdd"), B64("Relu6")}}}}};
  fused["num_args"] = I(1);
  y = RunOp("FusedDepthwiseConv2dNative", fused, {F(x, {1, H, W, C}), F(f, {kh, kw, C, M}), F(bias, {6})});
  for (size_t i = 0; i < want.size(); ++i) want[i] = std::min(6.f, std::max(0.f, want[i] + bias[i % 6]));
  ExpectNear(Vals(y[0]), want, 1e-5f);
}

TEST(TfjsOps, FusedConvBiasRelu) {
  const auto x = Random(4 * 4 * 2, 5), f = Random(1 * 1 * 2 * 3, 6);
  int oh = 0, ow = 0;
  auto want = NaiveConv(x, 4, 4, 2, f, 1, 1, 3, 1, false, false, 1, &oh, &ow);
  const std::vector<float> bias = {0.1f, -0.2f, 0.3f};
  for (size_t i = 0; i < want.size(); ++i) want[i] = std::max(0.f, want[i] + bias[i % 3]);
  const Json attr = {{"padding", S("VALID")},
                     {"fused_ops", {{"list", {{"s", {B64("BiasAdd"), B64("Relu")}}}}}},
                     {"num_args", I(1)}};
  const auto y = RunOp("_FusedConv2D", attr, {F(x, {1, 4, 4, 2}), F(f, {1, 1, 2, 3}), F(bias, {3})});
  ExpectNear(Vals(y[0]), want, 1e-5f);
  EXPECT_THROW(RunOp("_FusedConv2D", {{"fused_ops", {{"list", {{"s", {B64("FusedBatchNorm")}}}}}}}, {}), Error);
}

TEST(TfjsOps, ResizeBilinearModes) {
  const auto x = F({0.f, 10.f}, {1, 1, 2, 1});
  const auto size = Int({1, 4}, {2});
  // half-pixel centres: sources -0.25, 0.25, 0.75, 1.25
  ExpectNear(Vals(RunOp("ResizeBilinear", {{"half_pixel_centers", B(true)}}, {x, size})[0]), {0, 2.5f, 7.5f, 10}, 1e-6f);
  // legacy: sources 0, 0.5, 1, 1.5
  ExpectNear(Vals(RunOp("ResizeBilinear", {}, {x, size})[0]), {0, 5, 10, 10}, 1e-6f);
  // align corners, 2 -> 3: 0, 5, 10
  ExpectNear(Vals(RunOp("ResizeBilinear", {{"align_corners", B(true)}}, {x, Int({1, 3}, {2})})[0]), {0, 5, 10}, 1e-6f);
  // 2-D: the bilinear mix of four pixels
  const auto y = RunOp("ResizeBilinear", {{"half_pixel_centers", B(true)}},
                       {F({0, 1, 2, 3}, {1, 2, 2, 1}), Int({4, 4}, {2})})[0];
  EXPECT_NEAR(Vals(y)[5], 0.75f, 1e-6f);  // (0.25, 0.25) of [[0,1],[2,3]]: 0.25 + 2 * 0.25
}

TEST(TfjsOps, StridedSliceMasks) {
  const auto x = torch::arange(24, torch::kFloat).reshape({2, 3, 4});
  auto ss = [&](std::vector<int> b, std::vector<int> e, std::vector<int> s, int bm, int em, int elm, int nm, int sm) {
    const Json attr = {{"begin_mask", I(bm)},    {"end_mask", I(em)},         {"ellipsis_mask", I(elm)},
                       {"new_axis_mask", I(nm)}, {"shrink_axis_mask", I(sm)}};
    const int64_t n = static_cast<int64_t>(b.size());
    return RunOp("StridedSlice", attr, {x, Int(b, {n}), Int(e, {n}), Int(s, {n})})[0];
  };
  // x[:, :, newaxis]  (begin/end mask 3, new axis 4: as MoveNet MultiPose writes it)
  auto y = ss({0, 0, 0}, {0, 0, 0}, {1, 1, 1}, 3, 3, 0, 4, 0);
  EXPECT_EQ(Shape(y), (std::vector<int64_t>{2, 3, 1, 4}));
  EXPECT_EQ(Vals(y)[5], 5.f);
  // x[1] (shrink) -> 3x4 starting at 12
  y = ss({1}, {2}, {1}, 0, 0, 0, 0, 1);
  EXPECT_EQ(Shape(y), (std::vector<int64_t>{3, 4}));
  EXPECT_EQ(Vals(y)[0], 12.f);
  // x[..., 1:3]
  y = ss({0, 1}, {0, 3}, {1, 1}, 0, 0, 1, 0, 0);
  EXPECT_EQ(Shape(y), (std::vector<int64_t>{2, 3, 2}));
  const auto v = Vals(y);
  ExpectNear(std::vector<float>(v.begin(), v.begin() + 4), {1, 2, 5, 6}, 0);
  // x[:, ::-1, -1]: rows reversed, last column
  y = ss({0, 0, -1}, {0, 0, 0}, {1, -1, 1}, 3, 3, 0, 0, 4);
  EXPECT_EQ(Shape(y), (std::vector<int64_t>{2, 3}));
  ExpectNear(Vals(y), {11, 7, 3, 23, 19, 15}, 0);
  // x[0, 1:-1:2] on the last axis with a stride: begin 1, end -1, stride 2 -> columns 1
  y = ss({0, 0, 1}, {1, 3, -1}, {1, 1, 2}, 2, 2, 0, 0, 1);
  EXPECT_EQ(Shape(y), (std::vector<int64_t>{3, 1}));
  ExpectNear(Vals(y), {1, 5, 9}, 0);
  EXPECT_THROW(ss({5}, {6}, {1}, 0, 0, 0, 0, 1), Error);  // index out of range
  EXPECT_THROW(ss({0}, {1}, {0}, 0, 0, 0, 0, 0), Error);  // stride 0
}

TEST(TfjsOps, GatherNdAndGatherV2) {
  const auto p = torch::arange(12, torch::kFloat).reshape({3, 4});
  ExpectNear(Vals(RunOp("GatherNd", {}, {p, Int({1, 2, 0, 3}, {2, 2})})[0]), {6, 3}, 0);
  const auto rows = RunOp("GatherNd", {}, {p, Int({2, 0}, {2, 1})})[0];
  EXPECT_EQ(Shape(rows), (std::vector<int64_t>{2, 4}));
  EXPECT_EQ(Vals(rows)[0], 8.f);
  EXPECT_THROW(RunOp("GatherNd", {}, {p, Int({3, 0}, {1, 2})}), Error);
  const auto g = RunOp("GatherV2", {}, {p, Int({3, 1}, {2}), Scalar(1)})[0];
  EXPECT_EQ(Shape(g), (std::vector<int64_t>{3, 2}));
  ExpectNear(Vals(g), {3, 1, 7, 5, 11, 9}, 0);
}

TEST(TfjsOps, PoolingReductionsAndSelection) {
  const auto x = torch::arange(16, torch::kFloat).reshape({1, 4, 4, 1});
  const Json mp = {{"ksize", IList({1, 3, 3, 1})}, {"strides", IList({1, 1, 1, 1})}, {"padding", S("SAME")}};
  const auto m = Vals(RunOp("MaxPool", mp, {x})[0]);
  EXPECT_EQ(m[0], 5.f);    // max of rows 0-1, columns 0-1
  EXPECT_EQ(m[15], 15.f);
  EXPECT_EQ(m[5], 10.f);
  const auto v = F({3, 1, 4, 1, 5, 9, 2, 6}, {2, 4});
  const auto topk = RunOp("TopKV2", {{"sorted", B(true)}}, {v, Scalar(2)});
  ExpectNear(Vals(topk[0]), {4, 3, 9, 6}, 0);
  ExpectNear(Vals(topk[1]), {2, 0, 1, 3}, 0);
  EXPECT_EQ(topk[1].scalar_type(), torch::kInt);
  const auto am = RunOp("ArgMax", {{"output_type", {{"type", "DT_INT32"}}}}, {v, Scalar(1)})[0];
  ExpectNear(Vals(am), {2, 1}, 0);
  EXPECT_EQ(am.scalar_type(), torch::kInt);
  ExpectNear(Vals(RunOp("Sum", {{"keep_dims", B(true)}}, {v, Scalar(1)})[0]), {9, 22}, 0);
  ExpectNear(Vals(RunOp("Max", {}, {v, Int({0, 1}, {2})})[0]), {9}, 0);
  // Select with a vector condition picks whole rows.
  const auto sel = RunOp("Select", {}, {torch::tensor({true, false}), v, torch::zeros({2, 4})})[0];
  ExpectNear(Vals(sel), {3, 1, 4, 1, 0, 0, 0, 0}, 0);
  const auto split = RunOp("Split", {{"num_split", I(2)}}, {Scalar(1), v});
  ASSERT_EQ(split.size(), 2u);
  ExpectNear(Vals(split[1]), {4, 1, 2, 6}, 0);
}

TEST(TfjsOps, ShapesCastsAndIntegers) {
  const auto v = F({1, 2, 3, 4, 5, 6}, {2, 3});
  EXPECT_EQ(Shape(RunOp("Reshape", {}, {v, Int({3, -1}, {2})})[0]), (std::vector<int64_t>{3, 2}));
  EXPECT_EQ(Shape(RunOp("ExpandDims", {}, {v, Scalar(-1)})[0]), (std::vector<int64_t>{2, 3, 1}));
  EXPECT_EQ(Shape(RunOp("Squeeze", {{"squeeze_dims", IList({0})}}, {v.unsqueeze(0)})[0]), (std::vector<int64_t>{2, 3}));
  EXPECT_THROW(RunOp("Squeeze", {{"squeeze_dims", IList({1})}}, {v}), Error);
  const auto un = RunOp("Unpack", {{"axis", I(1)}, {"num", I(3)}}, {v});
  ASSERT_EQ(un.size(), 3u);
  ExpectNear(Vals(un[2]), {3, 6}, 0);
  const auto pk = RunOp("Pack", {{"axis", I(1)}}, {un[0], un[1]})[0];
  EXPECT_EQ(Shape(pk), (std::vector<int64_t>{2, 2}));
  ExpectNear(Vals(RunOp("ConcatV2", {}, {un[0], un[2], Scalar(0)})[0]), {1, 4, 3, 6}, 0);
  const auto sh = RunOp("Shape", {{"out_type", {{"type", "DT_INT32"}}}}, {v})[0];
  EXPECT_EQ(sh.scalar_type(), torch::kInt);
  ExpectNear(Vals(sh), {2, 3}, 0);
  // TensorFlow's integer semantics: floor division, truncating casts.
  ExpectNear(Vals(RunOp("FloorDiv", {}, {Int({-7, 7}, {2}), Int({2, 2}, {2})})[0]), {-4, 3}, 0);
  EXPECT_THROW(RunOp("FloorDiv", {}, {Int({1}, {1}), Int({0}, {1})}), Error);
  const auto c = RunOp("Cast", {{"DstT", {{"type", "DT_INT32"}}}}, {F({-1.7f, 2.9f}, {2})})[0];
  EXPECT_EQ(c.scalar_type(), torch::kInt);
  ExpectNear(Vals(c), {-1, 2}, 0);
  ExpectNear(Vals(RunOp("Range", {{"Tidx", {{"type", "DT_FLOAT"}}}}, {F({0}, {}), F({2}, {}), F({0.5f}, {})})[0]),
             {0, 0.5f, 1, 1.5f}, 0);
  ExpectNear(Vals(RunOp("Fill", {}, {Int({2, 2}, {2}), F({7}, {})})[0]), {7, 7, 7, 7}, 0);
  ExpectNear(Vals(RunOp("Tile", {}, {F({1, 2}, {1, 2}), Int({2, 1}, {2})})[0]), {1, 2, 1, 2}, 0);
  ExpectNear(Vals(RunOp("SquaredDifference", {}, {F({1, 5}, {2}), F({4}, {1})})[0]), {9, 1}, 0);
  ExpectNear(Vals(RunOp("AddN", {}, {F({1}, {1}), F({2}, {1}), F({3}, {1})})[0]), {6}, 0);
  EXPECT_THROW(RunOp("NoSuchOp", {}, {}), Error);
}

// The element-wise ops one by one against the C++ standard library.
TEST(TfjsOps, ElementWiseAgainstStd) {
  const std::vector<float> a = {0.5f, 1.5f, 2.f, 3.25f, 0.1f}, b = {2.f, 0.5f, 2.f, -1.5f, 0.3f};
  const std::vector<float> sa = {-1.7f, -0.5f, 0.f, 0.4f, 2.5f};
  const std::vector<std::pair<std::string, std::function<float(float)>>> unary = {
      {"Sigmoid", [](float x) { return 1.f / (1.f + std::exp(-x)); }},
      {"Tanh", [](float x) { return std::tanh(x); }},
      {"Relu", [](float x) { return std::max(x, 0.f); }},
      {"Relu6", [](float x) { return std::min(std::max(x, 0.f), 6.f); }},
      {"Elu", [](float x) { return x > 0 ? x : std::exp(x) - 1.f; }},
      {"Exp", [](float x) { return std::exp(x); }},
      {"Abs", [](float x) { return std::fabs(x); }},
      {"Neg", [](float x) { return -x; }},
      {"Square", [](float x) { return x * x; }},
      {"Floor", [](float x) { return std::floor(x); }},
      {"Ceil", [](float x) { return std::ceil(x); }},
      {"Round", [](float x) { return std::nearbyint(x); }},  // half to even, as TensorFlow
      {"Sign", [](float x) { return float((x > 0) - (x < 0)); }},
      {"Identity", [](float x) { return x; }}};
  for (const auto& [op, f] : unary) {
    const auto y = Vals(RunOp(op, {}, {F(sa, {5})})[0]);
    for (size_t i = 0; i < sa.size(); ++i) EXPECT_NEAR(y[i], f(sa[i]), 1e-6f) << op << " at " << sa[i];
  }
  const std::vector<std::pair<std::string, std::function<float(float)>>> positive = {
      {"Sqrt", [](float x) { return std::sqrt(x); }},
      {"Rsqrt", [](float x) { return 1.f / std::sqrt(x); }},
      {"Log", [](float x) { return std::log(x); }},
      {"Reciprocal", [](float x) { return 1.f / x; }}};
  for (const auto& [op, f] : positive) {
    const auto y = Vals(RunOp(op, {}, {F(a, {5})})[0]);
    for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(y[i], f(a[i]), 1e-5f) << op << " at " << a[i];
  }
  const std::vector<std::pair<std::string, std::function<float(float, float)>>> binary = {
      {"Add", [](float x, float y) { return x + y; }},
      {"AddV2", [](float x, float y) { return x + y; }},
      {"Sub", [](float x, float y) { return x - y; }},
      {"Mul", [](float x, float y) { return x * y; }},
      {"RealDiv", [](float x, float y) { return x / y; }},
      {"Div", [](float x, float y) { return x / y; }},
      {"FloorDiv", [](float x, float y) { return std::floor(x / y); }},
      {"FloorMod", [](float x, float y) { return x - std::floor(x / y) * y; }},
      {"Maximum", [](float x, float y) { return std::max(x, y); }},
      {"Minimum", [](float x, float y) { return std::min(x, y); }},
      {"Pow", [](float x, float y) { return std::pow(x, y); }},
      {"Less", [](float x, float y) { return float(x < y); }},
      {"LessEqual", [](float x, float y) { return float(x <= y); }},
      {"Greater", [](float x, float y) { return float(x > y); }},
      {"GreaterEqual", [](float x, float y) { return float(x >= y); }},
      {"Equal", [](float x, float y) { return float(x == y); }},
      {"NotEqual", [](float x, float y) { return float(x != y); }}};
  for (const auto& [op, f] : binary) {
    const auto y = Vals(RunOp(op, {}, {F(a, {5}), F(b, {5})})[0]);
    for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(y[i], f(a[i], b[i]), 1e-5f) << op << " at " << a[i] << ", " << b[i];
  }
  // Integer Div truncates toward zero (TensorFlow), FloorDiv floors.
  ExpectNear(Vals(RunOp("Div", {}, {Int({-7, 7}, {2}), Int({2, 2}, {2})})[0]), {-3, 3}, 0);
  const auto t = torch::tensor({true, true, false, false}), u = torch::tensor({true, false, true, false});
  ExpectNear(Vals(RunOp("LogicalAnd", {}, {t, u})[0]), {1, 0, 0, 0}, 0);
  ExpectNear(Vals(RunOp("LogicalOr", {}, {t, u})[0]), {1, 1, 1, 0}, 0);
  ExpectNear(Vals(RunOp("LogicalNot", {}, {t})[0]), {0, 0, 1, 1}, 0);
  // Broadcasting: (2,1) with (3,)
  EXPECT_EQ(Shape(RunOp("Mul", {}, {F({1, 2}, {2, 1}), F({1, 2, 3}, {3})})[0]), (std::vector<int64_t>{2, 3}));
}

TEST(TfjsOps, MatricesPaddingAndTheOtherReductions) {
  const auto m = F({1, 2, 3, 4, 5, 6}, {2, 3});
  ExpectNear(Vals(RunOp("Transpose", {}, {m, Int({1, 0}, {2})})[0]), {1, 4, 2, 5, 3, 6}, 0);
  // (2x3) x (3x2) with transpose_b of a (2x3): [[1,2,3],[4,5,6]] x [[1,4],[2,5],[3,6]]
  ExpectNear(Vals(RunOp("MatMul", {{"transpose_b", B(true)}}, {m, m})[0]), {14, 32, 32, 77}, 0);
  const auto p = RunOp("Pad", {}, {F({1, 2}, {1, 2}), Int({1, 0, 0, 2}, {2, 2})})[0];
  EXPECT_EQ(Shape(p), (std::vector<int64_t>{2, 4}));
  ExpectNear(Vals(p), {0, 0, 0, 0, 1, 2, 0, 0}, 0);
  const auto sm = Vals(RunOp("Softmax", {}, {F({0, std::log(3.f)}, {1, 2})})[0]);
  ExpectNear(sm, {0.25f, 0.75f}, 1e-6f);
  ExpectNear(Vals(RunOp("Mean", {}, {m, Scalar(1)})[0]), {2, 5}, 1e-6f);
  ExpectNear(Vals(RunOp("Prod", {}, {m, Scalar(0)})[0]), {4, 10, 18}, 0);
  ExpectNear(Vals(RunOp("Min", {{"keep_dims", B(true)}}, {m, Scalar(1)})[0]), {1, 4}, 0);
  ExpectNear(Vals(RunOp("All", {}, {torch::tensor({true, false, true, true}).view({2, 2}), Scalar(1)})[0]), {0, 1}, 0);
  ExpectNear(Vals(RunOp("Any", {}, {torch::tensor({false, false, true, false}).view({2, 2}), Scalar(1)})[0]), {0, 1}, 0);
  // SelectV2 broadcasts its condition; Size counts elements.
  ExpectNear(Vals(RunOp("SelectV2", {}, {torch::tensor({true, false}), m.slice(1, 0, 2), torch::zeros({2, 2})})[0]),
             {1, 0, 4, 0}, 0);
  ExpectNear(Vals(RunOp("Size", {}, {m})[0]), {6}, 0);
  EXPECT_THROW(RunOp("Fill", {}, {Int({1 << 20, 1 << 20}, {2}), F({1}, {})}), Error);  // 2^40 elements
}

// ---- whole graphs -----------------------------------------------------------

// x (float 1x2) * w (float16-quantised) + b (uint8-quantised) -> Identity
Json TinyModel() {
  Json nodes = Json::array();
  nodes.push_back({{"name", "x"}, {"op", "Placeholder"},
                   {"attr", {{"dtype", {{"type", "DT_FLOAT"}}},
                             {"shape", {{"shape", {{"dim", {{{"size", "1"}}, {{"size", "2"}}}}}}}}}}});
  nodes.push_back({{"name", "w"}, {"op", "Const"}});
  nodes.push_back({{"name", "b"}, {"op", "Const"}});
  nodes.push_back({{"name", "mul"}, {"op", "Mul"}, {"input", {"x", "w"}}});
  nodes.push_back({{"name", "add"}, {"op", "AddV2"}, {"input", {"mul", "b", "^w"}}});
  nodes.push_back({{"name", "Identity"}, {"op", "Identity"}, {"input", {"add"}}});
  Json weights = Json::array();
  weights.push_back({{"name", "w"}, {"shape", {2}}, {"dtype", "float32"}, {"quantization", {{"dtype", "float16"}}}});
  weights.push_back({{"name", "b"},
                     {"shape", {2}},
                     {"dtype", "float32"},
                     {"quantization", {{"dtype", "uint8"}, {"scale", 0.5}, {"min", -1.0}}}});
  return {{"format", "graph-model"},
          {"modelTopology", {{"node", nodes}}},
          {"weightsManifest", {{{"paths", {"w.bin"}}, {"weights", weights}}}},
          {"signature", {{"inputs", {{"x", {{"name", "x:0"}}}}}, {"outputs", {{"y", {{"name", "Identity:0"}}}}}}}};
}

std::string TinyShard() {
  // float16 2.0 = 0x4000, -0.5 = 0xB800; uint8 4 -> 4*0.5-1 = 1, 0 -> -1
  const unsigned char bytes[] = {0x00, 0x40, 0x00, 0xB8, 4, 0};
  return std::string(reinterpret_cast<const char*>(bytes), sizeof(bytes));
}

TEST(TfjsGraph, RunsATinyQuantisedModel) {
  const std::string shard = TinyShard();
  const GraphModel m = GraphModel::Parse(TinyModel().dump(), [&](const std::string&) { return shard; }, "tiny");
  ASSERT_EQ(m.InputNames().size(), 1u);
  EXPECT_EQ(m.InputShapes()[0], (std::vector<int64_t>{1, 2}));
  const auto y = m.Run({F({3, 4}, {1, 2})});
  ASSERT_EQ(y.size(), 1u);
  ExpectNear(Vals(y[0]), {3 * 2.f + 1.f, 4 * -0.5f - 1.f}, 1e-6f);
  EXPECT_EQ(m.WeightBytes(), 6);
  // Wrong dtype or shape of the input.
  EXPECT_THROW(m.Run({Int({3, 4}, {1, 2})}), Error);
  EXPECT_THROW(m.Run({F({3, 4, 5}, {1, 3})}), Error);
  EXPECT_THROW(m.Run({}), Error);
}

TEST(TfjsGraph, BrokenModelsSayWhatIsWrong) {
  const std::string shard = TinyShard();
  auto parse = [&](const Json& j, const std::string& bytes) {
    GraphModel::Parse(j.dump(), [&](const std::string&) { return bytes; }, "broken.json");
  };
  // An op we do not run: named, with the node.
  Json j = TinyModel();
  j["modelTopology"]["node"][3]["op"] = "Conv3D";
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "Conv3D");
  // A short shard and one too long.
  EXPECT_TRIPOSE_ERROR(parse(TinyModel(), shard.substr(0, 5)), "a shard is missing or short");
  EXPECT_TRIPOSE_ERROR(parse(TinyModel(), shard + "x"), "the manifest's weights");
  // Malformed manifests.
  j = TinyModel();
  j.erase("weightsManifest");
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "weightsManifest");
  j = TinyModel();
  j["weightsManifest"][0]["weights"][0]["shape"] = {-2};
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "bad dimension");
  j = TinyModel();
  j["weightsManifest"][0]["weights"][0]["quantization"]["dtype"] = "int4";
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "int4");
  j = TinyModel();
  j["weightsManifest"][0]["weights"][1]["name"] = "other";
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "Const node b has no weight");
  // An input naming no node, a cycle, a Layers model.
  j = TinyModel();
  j["modelTopology"]["node"][3]["input"] = {"x", "nowhere"};
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "nowhere");
  j = TinyModel();
  j["modelTopology"]["node"][3]["input"] = {"x", "add"};
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "cycle");
  j = TinyModel();
  j["format"] = "layers-model";
  EXPECT_TRIPOSE_ERROR(parse(j, shard), "graph-model");
  EXPECT_TRIPOSE_ERROR(parse(Json::array(), shard), "not a TensorFlow.js model");
  // A missing shard file on disk.
  const std::string dir = std::string(::testing::TempDir()) + "/tfjs_missing_shard";
  MakeDirs(dir);
  std::remove((dir + "/w.bin").c_str());
  WriteFileAtomic(dir + "/model.json", TinyModel().dump());
  EXPECT_TRIPOSE_ERROR(GraphModel::Load(dir + "/model.json"), "w.bin is missing");
  WriteFileAtomic(dir + "/w.bin", shard);
  EXPECT_NO_THROW(GraphModel::Load(dir + "/model.json"));
  // A shard path that leaves the folder.
  j = TinyModel();
  j["weightsManifest"][0]["paths"] = {"../w.bin"};
  WriteFileAtomic(dir + "/model.json", j.dump());
  EXPECT_TRIPOSE_ERROR(GraphModel::Load(dir + "/model.json"), "leaves the model's folder");
}

// ---- the MoveNet models against @tensorflow/tfjs -------------------------------

std::string ModelPath(const std::string& name) {
  return std::string(TRIPOSE_SOURCE_DIR) + "/third_party/models/movenet/" + name + "/model.json";
}

bool HaveReference() {
  return PathExists(std::string(TRIPOSE_SOURCE_DIR) + "/third_party/models/node_modules/@tensorflow/tfjs/package.json") &&
         std::system("node --version >/dev/null 2>&1") == 0;
}

// A frame-like input: smooth gradients with a bright figure, not noise, so
// that the keypoint decoding sees peaks.
torch::Tensor Picture(int64_t h, int64_t w, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_int_distribution<int> u(0, 40);
  auto y = torch::arange(h).view({h, 1, 1}).to(torch::kFloat), x = torch::arange(w).view({1, w, 1}).to(torch::kFloat);
  auto c = torch::tensor({0.3f, 0.6f, 0.9f}).view({1, 1, 3});
  torch::Tensor img = (y * 0.4f + x * 0.3f) * c + 20.f;
  // a "person": an ellipse body and a head
  const float cx = w * 0.5f, cy = h * 0.55f;
  auto body = ((x - cx) / (w * 0.12f)).pow(2) + ((y - cy) / (h * 0.3f)).pow(2) < 1;
  auto head = ((x - cx) / (w * 0.06f)).pow(2) + ((y - (cy - h * 0.36f)) / (h * 0.07f)).pow(2) < 1;
  img = torch::where(body | head, torch::full_like(img, 200.f), img);
  img = img + torch::randint(0, 1 + u(g), img.sizes(), torch::TensorOptions().dtype(torch::kFloat));
  return img.clamp(0, 255).to(torch::kInt).unsqueeze(0).contiguous();
}

void CompareWithReference(const std::string& name, const torch::Tensor& input, double tol) {
  const std::string dir = std::string(::testing::TempDir()) + "/tfjs_ref_" + name;
  MakeDirs(dir);
  // float32 .npy (integer values: exact); the script casts to the model's int32.
  const torch::Tensor c = input.to(torch::kFloat).contiguous();
  WriteNpyF32(dir + "/input.npy", std::vector<int64_t>(input.sizes().begin(), input.sizes().end()),
              std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel()));
  const std::string cmd = "node " + std::string(TRIPOSE_SOURCE_DIR) + "/scripts/tfjs_reference.js " + ModelPath(name) +
                          " " + dir + "/ref.json " + dir + "/input.npy 2>" + dir + "/node.log";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << ReadFile(dir + "/node.log");
  const Json ref = ReadJsonFile(dir + "/ref.json");
  const GraphModel m = GraphModel::Load(ModelPath(name));
  const auto out = m.Run({input});
  ASSERT_EQ(out.size(), ref["outputs"].size());
  for (size_t k = 0; k < out.size(); ++k) {
    const auto got = Vals(out[k]);
    const auto& want = ref["outputs"][k]["data"];
    ASSERT_EQ(got.size(), want.size()) << name;
    double worst = 0;
    for (size_t i = 0; i < got.size(); ++i) worst = std::max(worst, std::abs(double(got[i]) - want[i].get<double>()));
    std::cout << "[tfjs] " << name << " output " << k << " " << got.size()
              << " values, max |ours - tfjs| = " << worst << "\n";
    EXPECT_LE(worst, tol) << name;
  }
}

TEST(TfjsReference, MoveNetSinglePoseMatchesTfjs) {
  if (!PathExists(ModelPath("lightning")) || !HaveReference())
    GTEST_SKIP() << "MoveNet or node/@tensorflow/tfjs absent (scripts/vendor_models.sh)";
  // Keypoints are normalised to the input: 1e-3 of the input size, and
  // confidences within 1e-3 (issue's bound), on two pictures each.
  CompareWithReference("lightning", Picture(192, 192, 1), 1e-3);
  CompareWithReference("lightning", Picture(192, 192, 2), 1e-3);
  CompareWithReference("thunder", Picture(256, 256, 3), 1e-3);
}

TEST(TfjsReference, MoveNetMultiPoseMatchesTfjs) {
  if (!PathExists(ModelPath("multipose")) || !HaveReference())
    GTEST_SKIP() << "MoveNet or node/@tensorflow/tfjs absent (scripts/vendor_models.sh)";
  CompareWithReference("multipose", Picture(256, 320, 4), 1e-3);
}

}  // namespace
}  // namespace tripose::tfjs
