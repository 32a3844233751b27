#include "tripose/detect/tfjs_graph.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"

namespace tripose::tfjs {
namespace {

using torch::Tensor;
using Tensors = std::vector<Tensor>;
// A compiled node: its attributes parsed once, constant filters prepared.
using OpFn = std::function<Tensors(const Tensors&)>;

// ---- attributes -------------------------------------------------------------

std::string Base64Decode(const std::string& in, const std::string& where) {
  auto value = [&](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+' || c == '-') return 62;
    if (c == '/' || c == '_') return 63;
    return -1;
  };
  std::string out;
  unsigned acc = 0;  // holds the `bits` bits not yet written (< 8 after each step)
  int bits = 0;
  for (char c : in) {
    if (c == '=') break;
    const int v = value(c);
    TRIPOSE_CHECK(v >= 0, where << ": not base64");
    acc = ((acc << 6) | static_cast<unsigned>(v)) & 0x3fffu;
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<char>((acc >> bits) & 0xffu));
      acc &= (1u << bits) - 1u;
    }
  }
  return out;
}

int64_t JsonInt(const Json& v, const std::string& where) {
  if (v.is_number_integer()) return v.get<int64_t>();
  if (v.is_string()) {
    const std::string s = v.get<std::string>();
    size_t pos = 0;
    int64_t x = 0;
    try {
      x = std::stoll(s, &pos);
    } catch (const std::exception&) {
      pos = 0;
    }
    TRIPOSE_CHECK(pos == s.size() && !s.empty(), where << ": \"" << s << "\" is not an integer");
    return x;
  }
  TRIPOSE_FAIL(where << ": expected an integer");
}

const Json* Attr(const Json& attr, const std::string& key) {
  if (!attr.is_object()) return nullptr;
  auto it = attr.find(key);
  return it == attr.end() ? nullptr : &*it;
}

int64_t AttrI(const Json& attr, const std::string& key, int64_t def) {
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("i")) return def;
  return JsonInt((*a)["i"], "attribute " + key);
}

bool AttrB(const Json& attr, const std::string& key, bool def) {
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("b")) return def;
  TRIPOSE_CHECK((*a)["b"].is_boolean(), "attribute " << key << ": expected a boolean");
  return (*a)["b"].get<bool>();
}

double AttrF(const Json& attr, const std::string& key, double def) {
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("f")) return def;
  const Json& f = (*a)["f"];
  TRIPOSE_CHECK(f.is_number(), "attribute " << key << ": expected a number");
  return f.get<double>();
}

std::string AttrS(const Json& attr, const std::string& key, const std::string& def) {
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("s")) return def;
  TRIPOSE_CHECK((*a)["s"].is_string(), "attribute " << key << ": expected a string");
  return Base64Decode((*a)["s"].get<std::string>(), "attribute " + key);
}

std::string AttrType(const Json& attr, const std::string& key, const std::string& def) {
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("type")) return def;
  TRIPOSE_CHECK((*a)["type"].is_string(), "attribute " << key << ": expected a type name");
  return (*a)["type"].get<std::string>();
}

std::vector<int64_t> AttrIList(const Json& attr, const std::string& key) {
  std::vector<int64_t> out;
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("list")) return out;
  const Json& l = (*a)["list"];
  if (!l.is_object() || !l.contains("i")) return out;
  TRIPOSE_CHECK(l["i"].is_array(), "attribute " << key << ": expected a list");
  for (const Json& v : l["i"]) out.push_back(JsonInt(v, "attribute " + key));
  return out;
}

std::vector<std::string> AttrSList(const Json& attr, const std::string& key) {
  std::vector<std::string> out;
  const Json* a = Attr(attr, key);
  if (!a || !a->is_object() || !a->contains("list")) return out;
  const Json& l = (*a)["list"];
  if (!l.is_object() || !l.contains("s")) return out;
  TRIPOSE_CHECK(l["s"].is_array(), "attribute " << key << ": expected a list");
  for (const Json& v : l["s"]) {
    TRIPOSE_CHECK(v.is_string(), "attribute " << key << ": expected strings");
    out.push_back(Base64Decode(v.get<std::string>(), "attribute " + key));
  }
  return out;
}

// ---- tensor helpers ---------------------------------------------------------

std::vector<int64_t> IntList(const Tensor& t, const char* what) {
  TRIPOSE_CHECK(t.dim() <= 1, what << " must be a scalar or a vector, not rank " << t.dim());
  TRIPOSE_CHECK(!t.is_floating_point() && t.scalar_type() != torch::kBool, what << " must be integers");
  const Tensor c = t.to(torch::kCPU, torch::kLong).contiguous();
  const int64_t* p = c.data_ptr<int64_t>();
  return std::vector<int64_t>(p, p + c.numel());
}

int64_t ScalarInt(const Tensor& t, const char* what) {
  const std::vector<int64_t> v = IntList(t, what);
  TRIPOSE_CHECK(v.size() == 1, what << " must hold one value, not " << v.size());
  return v[0];
}

int64_t Axis(int64_t axis, int64_t rank, const char* what) {
  const int64_t a = axis < 0 ? axis + rank : axis;
  TRIPOSE_CHECK(a >= 0 && a < std::max<int64_t>(rank, 1), what << " " << axis << " is out of range for rank " << rank);
  return a;
}

// Ops that make tensors of a size the graph computes (Fill, Tile, Pad,
// ResizeBilinear, Range) refuse more than this many elements.
constexpr int64_t kMaxMadeElements = int64_t(1) << 28;

void CheckMadeSize(const std::vector<int64_t>& shape, const char* op) {
  int64_t n = 1;
  for (int64_t d : shape) {
    TRIPOSE_CHECK(d >= 0, op << ": negative dimension " << d);
    TRIPOSE_CHECK(d == 0 || n <= kMaxMadeElements / d, op << ": the result would exceed " << kMaxMadeElements << " elements");
    n *= d;
  }
}

void NeedInputs(const Tensors& in, size_t n, const std::string& op) {
  TRIPOSE_CHECK(in.size() >= n, op << " needs " << n << " inputs, got " << in.size());
}

Tensor Activation(const std::string& name, const Tensor& x, const Tensor& alpha, double leaky_alpha) {
  if (name == "Relu") return torch::relu(x);
  if (name == "Relu6") return torch::clamp(x, 0.0, 6.0);
  if (name == "Elu") return torch::elu(x);
  if (name == "Sigmoid") return torch::sigmoid(x);
  if (name == "Tanh") return torch::tanh(x);
  if (name == "LeakyRelu") return torch::leaky_relu(x, leaky_alpha);
  if (name == "Prelu") {
    TRIPOSE_CHECK(alpha.defined(), "Prelu needs its alpha input");
    return torch::where(x >= 0, x, x * alpha);
  }
  TRIPOSE_FAIL("unsupported fused activation \"" << name << "\"");
}

// TensorFlow's padding for one spatial dimension: (before, after).
std::pair<int64_t, int64_t> SamePadding(int64_t in, int64_t k, int64_t s, int64_t d) {
  const int64_t out = (in + s - 1) / s;
  const int64_t eff = (k - 1) * d + 1;
  const int64_t total = std::max<int64_t>((out - 1) * s + eff - in, 0);
  return {total / 2, total - total / 2};
}

struct Conv2dSpec {
  bool depthwise = false;
  std::vector<std::string> fused;  // BiasAdd then an activation
  int64_t num_args = 0;
  std::string padding;  // SAME | VALID | EXPLICIT
  std::vector<int64_t> explicit_pads;
  int64_t sh = 1, sw = 1, dh = 1, dw = 1;
  double leaky_alpha = 0.2;
};

Conv2dSpec ParseConv(const std::string& op, const Json& attr) {
  Conv2dSpec c;
  c.depthwise = op == "DepthwiseConv2dNative" || op == "FusedDepthwiseConv2dNative";
  const std::string fmt = AttrS(attr, "data_format", "NHWC");
  TRIPOSE_CHECK(fmt == "NHWC", op << ": data_format " << fmt << " is not supported (NHWC only)");
  std::vector<int64_t> st = AttrIList(attr, "strides"), di = AttrIList(attr, "dilations");
  if (st.empty()) st = {1, 1, 1, 1};
  if (di.empty()) di = {1, 1, 1, 1};
  TRIPOSE_CHECK(st.size() == 4 && di.size() == 4, op << ": strides and dilations need 4 values");
  TRIPOSE_CHECK(st[0] == 1 && st[3] == 1 && di[0] == 1 && di[3] == 1, op << ": batch/channel strides must be 1");
  c.sh = st[1], c.sw = st[2], c.dh = di[1], c.dw = di[2];
  TRIPOSE_CHECK(c.sh > 0 && c.sw > 0 && c.dh > 0 && c.dw > 0, op << ": strides and dilations must be positive");
  c.padding = AttrS(attr, "padding", "VALID");
  TRIPOSE_CHECK(c.padding == "SAME" || c.padding == "VALID" || c.padding == "EXPLICIT",
                op << ": padding " << c.padding << " is not supported");
  if (c.padding == "EXPLICIT") {
    c.explicit_pads = AttrIList(attr, "explicit_paddings");
    TRIPOSE_CHECK(c.explicit_pads.size() == 8, op << ": EXPLICIT padding needs 8 explicit_paddings");
    for (int64_t p : c.explicit_pads) TRIPOSE_CHECK(p >= 0, op << ": negative padding");
  }
  c.fused = AttrSList(attr, "fused_ops");
  c.num_args = AttrI(attr, "num_args", 0);
  c.leaky_alpha = AttrF(attr, "leakyrelu_alpha", 0.2);
  if (!c.fused.empty()) {
    TRIPOSE_CHECK(c.fused[0] == "BiasAdd", op << ": fused op " << c.fused[0] << " is not supported (BiasAdd first)");
    TRIPOSE_CHECK(c.fused.size() <= 2, op << ": more than BiasAdd and one activation fused");
    if (c.fused.size() == 2) Activation(c.fused[1], torch::zeros({1}), torch::zeros({1}), c.leaky_alpha);
  }
  return c;
}

// TensorFlow filter -> LibTorch weight: HWIO -> OIHW; depthwise HWCM -> (C*M)1HW.
Tensor ConvWeight(const Tensor& f, bool depthwise) {
  TRIPOSE_CHECK(f.dim() == 4, "a conv filter must have rank 4, not " << f.dim());
  TRIPOSE_CHECK(f.is_floating_point(), "a conv filter must be float");
  if (!depthwise) return f.permute({3, 2, 0, 1}).contiguous(torch::MemoryFormat::ChannelsLast);
  const int64_t h = f.size(0), w = f.size(1), c = f.size(2), m = f.size(3);
  return f.reshape({h, w, c * m}).permute({2, 0, 1}).reshape({c * m, 1, h, w}).contiguous(torch::MemoryFormat::ChannelsLast);
}

Tensor RunConv(const Conv2dSpec& c, const Tensor& x, const Tensor& weight, const Tensor& bias, const Tensor& alpha) {
  TRIPOSE_CHECK(x.dim() == 4, "conv input must be NHWC (rank 4), not rank " << x.dim());
  TRIPOSE_CHECK(x.is_floating_point(), "conv input must be float");
  const int64_t kh = weight.size(2), kw = weight.size(3);
  const int64_t groups = c.depthwise ? x.size(3) : 1;
  TRIPOSE_CHECK(weight.size(1) * groups == x.size(3),
                "conv filter has " << weight.size(1) * groups << " input channels, the input " << x.size(3));
  Tensor xc = x.permute({0, 3, 1, 2});  // NCHW view of NHWC memory: channels-last
  int64_t pt = 0, pb = 0, pl = 0, pr = 0;
  if (c.padding == "SAME") {
    std::tie(pt, pb) = SamePadding(x.size(1), kh, c.sh, c.dh);
    std::tie(pl, pr) = SamePadding(x.size(2), kw, c.sw, c.dw);
  } else if (c.padding == "EXPLICIT") {
    pt = c.explicit_pads[2], pb = c.explicit_pads[3], pl = c.explicit_pads[4], pr = c.explicit_pads[5];
  }
  std::vector<int64_t> pad = {0, 0};
  if (pt == pb && pl == pr) {
    pad = {pt, pl};
  } else {
    xc = torch::constant_pad_nd(xc, {pl, pr, pt, pb}, 0.0);
  }
  Tensor y = torch::conv2d(xc, weight, bias, {c.sh, c.sw}, pad, {c.dh, c.dw}, groups);
  if (c.fused.size() == 2) y = Activation(c.fused[1], y, alpha.defined() ? alpha.view({1, -1, 1, 1}) : alpha, c.leaky_alpha);
  return y.permute({0, 2, 3, 1});
}

OpFn CompileConv(const std::string& op, const Json& attr, const std::vector<Tensor>& consts) {
  const Conv2dSpec c = ParseConv(op, attr);
  Tensor w_const;
  if (consts.size() > 1 && consts[1].defined()) w_const = ConvWeight(consts[1], c.depthwise);
  return [c, w_const, op](const Tensors& in) -> Tensors {
    const size_t need = 2 + (c.fused.empty() ? 0 : static_cast<size_t>(std::max<int64_t>(c.num_args, 1)));
    NeedInputs(in, need, op);
    const Tensor w = w_const.defined() ? w_const : ConvWeight(in[1], c.depthwise);
    Tensor bias, alpha;
    if (!c.fused.empty()) {
      bias = in[2].reshape({-1}).to(in[0].scalar_type());
      TRIPOSE_CHECK(bias.numel() == w.size(0), op << ": bias has " << bias.numel() << " values for " << w.size(0)
                                                  << " channels");
      if (c.fused.size() == 2 && c.fused[1] == "Prelu") {
        NeedInputs(in, 4, op);
        alpha = in[3].reshape({-1});
      }
    }
    return {RunConv(c, in[0], w, bias, alpha)};
  };
}

// ---- StridedSlice -----------------------------------------------------------

Tensor StridedSlice(const Tensor& x, const std::vector<int64_t>& begin, const std::vector<int64_t>& end,
                    const std::vector<int64_t>& strides, int64_t begin_mask, int64_t end_mask, int64_t ellipsis_mask,
                    int64_t new_axis_mask, int64_t shrink_mask) {
  const size_t n = begin.size();
  TRIPOSE_CHECK(end.size() == n && strides.size() == n, "StridedSlice: begin, end and strides differ in length");
  enum Kind { kEllipsis, kNewAxis, kShrink, kSlice };
  struct Item {
    Kind kind;
    size_t i;
  };
  std::vector<Item> items;
  bool have_ellipsis = false;
  for (size_t i = 0; i < n; ++i) {
    const int64_t bit = int64_t(1) << std::min<size_t>(i, 62);
    if (ellipsis_mask & bit) {
      TRIPOSE_CHECK(!have_ellipsis, "StridedSlice: more than one ellipsis");
      have_ellipsis = true;
      items.push_back({kEllipsis, i});
    } else if (new_axis_mask & bit) {
      items.push_back({kNewAxis, i});
    } else if (shrink_mask & bit) {
      items.push_back({kShrink, i});
    } else {
      items.push_back({kSlice, i});
    }
  }
  if (!have_ellipsis) items.push_back({kEllipsis, n});
  int64_t consumed = 0;
  for (const Item& it : items) consumed += (it.kind == kShrink || it.kind == kSlice) ? 1 : 0;
  const int64_t rank = x.dim();
  TRIPOSE_CHECK(consumed <= rank, "StridedSlice: " << consumed << " indices for a rank-" << rank << " tensor");
  Tensor y = x;
  std::vector<int64_t> out_shape;  // -1: keep dim d, -2: new axis
  std::vector<int> plan;           // 0 keep, 1 new axis
  int64_t d = 0;
  for (const Item& it : items) {
    if (it.kind == kEllipsis) {
      for (int64_t k = 0; k < rank - consumed; ++k, ++d) plan.push_back(0);
      continue;
    }
    if (it.kind == kNewAxis) {
      plan.push_back(1);
      continue;
    }
    const int64_t size = y.size(d);
    const int64_t bit = int64_t(1) << std::min<size_t>(it.i, 62);
    if (it.kind == kShrink) {
      int64_t b = begin[it.i];
      if (b < 0) b += size;
      TRIPOSE_CHECK(b >= 0 && b < size, "StridedSlice: index " << begin[it.i] << " out of range for size " << size);
      y = y.narrow(d, b, 1);
      plan.push_back(2);
      ++d;
      continue;
    }
    const int64_t s = strides[it.i];
    TRIPOSE_CHECK(s != 0, "StridedSlice: stride 0");
    int64_t b = begin[it.i], e = end[it.i];
    int64_t length = 0;
    if (s > 0) {
      if (begin_mask & bit) b = 0;
      if (end_mask & bit) e = size;
      if (b < 0) b += size;
      if (e < 0) e += size;
      b = std::clamp<int64_t>(b, 0, size);
      e = std::clamp<int64_t>(e, 0, size);
      length = e > b ? (e - b + s - 1) / s : 0;
      y = length > 0 ? y.slice(d, b, b + (length - 1) * s + 1, s) : y.narrow(d, 0, 0);
    } else {
      if (begin_mask & bit) b = size - 1;
      if (b < 0) b += size;
      if (end_mask & bit) {
        e = -1;
      } else if (e < 0) {
        e += size;
      }
      b = std::clamp<int64_t>(b, -1, size - 1);
      e = std::clamp<int64_t>(e, -1, size - 1);
      length = b > e ? (b - e + (-s) - 1) / (-s) : 0;
      if (length > 0) {
        const Tensor idx = torch::arange(b, b + s * length, s, torch::TensorOptions().dtype(torch::kLong).device(y.device()))
                               .slice(0, 0, length);
        y = y.index_select(d, idx);
      } else {
        y = y.narrow(d, 0, 0);
      }
    }
    plan.push_back(0);
    ++d;
  }
  d = 0;
  for (int p : plan) {
    if (p == 1) {
      out_shape.push_back(1);
    } else {
      if (p == 0) out_shape.push_back(y.size(d));
      ++d;
    }
  }
  return y.reshape(out_shape);
}

// ---- ResizeBilinear ----------------------------------------------------------

// TensorFlow's source positions for one axis: (lower, upper, lerp).
void ResizeAxis(int64_t in, int64_t out, bool align_corners, bool half_pixel, const torch::Device& dev, Tensor* lo,
                Tensor* hi, Tensor* frac) {
  const double scale = (align_corners && out > 1) ? double(in - 1) / double(out - 1) : double(in) / double(out);
  const Tensor o = torch::arange(out, torch::TensorOptions().dtype(torch::kDouble));
  const Tensor src = half_pixel ? (o + 0.5) * scale - 0.5 : o * scale;
  const Tensor f = torch::floor(src);
  *lo = torch::clamp(f, 0, double(in - 1)).to(torch::kLong).to(dev);
  *hi = torch::clamp(torch::ceil(src), 0, double(in - 1)).to(torch::kLong).to(dev);
  *frac = (src - f).to(torch::kFloat).to(dev);
}

Tensor ResizeBilinear(const Tensor& x, int64_t oh, int64_t ow, bool align_corners, bool half_pixel) {
  TRIPOSE_CHECK(x.dim() == 4, "ResizeBilinear needs NHWC (rank 4), not rank " << x.dim());
  TRIPOSE_CHECK(oh > 0 && ow > 0 && oh <= 1 << 16 && ow <= 1 << 16, "ResizeBilinear: size " << oh << "x" << ow);
  TRIPOSE_CHECK(x.size(1) > 0 && x.size(2) > 0, "ResizeBilinear: empty image");
  CheckMadeSize({x.size(0), oh, ow, x.size(3)}, "ResizeBilinear");
  const Tensor xf = x.to(torch::kFloat);
  Tensor ylo, yhi, yf, xlo, xhi, xfr;
  ResizeAxis(x.size(1), oh, align_corners, half_pixel, x.device(), &ylo, &yhi, &yf);
  ResizeAxis(x.size(2), ow, align_corners, half_pixel, x.device(), &xlo, &xhi, &xfr);
  const Tensor top = xf.index_select(1, ylo), bottom = xf.index_select(1, yhi);
  const Tensor wx = xfr.view({1, 1, ow, 1});
  const Tensor tl = top.index_select(2, xlo), tr = top.index_select(2, xhi);
  const Tensor bl = bottom.index_select(2, xlo), br = bottom.index_select(2, xhi);
  const Tensor t = tl + (tr - tl) * wx;
  const Tensor b = bl + (br - bl) * wx;
  return t + (b - t) * yf.view({1, oh, 1, 1});
}

// ---- the op table ------------------------------------------------------------

Tensor Cast(const Tensor& x, torch::ScalarType t) { return x.to(t); }

Tensor ReduceOver(const Tensor& x, const Tensor& axes_t, bool keep, const std::string& op) {
  std::vector<int64_t> axes = IntList(axes_t, "reduction_indices");
  for (int64_t& a : axes) a = Axis(a, x.dim(), "reduction axis");
  std::sort(axes.begin(), axes.end());
  axes.erase(std::unique(axes.begin(), axes.end()), axes.end());
  if (axes.empty()) return x;
  if (op == "Sum") return x.sum(axes, keep);
  if (op == "Mean") return x.to(x.is_floating_point() ? x.scalar_type() : torch::kFloat).mean(axes, keep).to(x.scalar_type());
  if (op == "Prod") {
    Tensor y = x;
    for (auto it = axes.rbegin(); it != axes.rend(); ++it) y = y.prod(*it, keep);
    return y;
  }
  if (op == "Max") return x.amax(axes, keep);
  if (op == "Min") return x.amin(axes, keep);
  if (op == "All") {
    Tensor y = x.to(torch::kBool);
    for (auto it = axes.rbegin(); it != axes.rend(); ++it) y = y.all(*it, keep);
    return y;
  }
  if (op == "Any") {
    Tensor y = x.to(torch::kBool);
    for (auto it = axes.rbegin(); it != axes.rend(); ++it) y = y.any(*it, keep);
    return y;
  }
  TRIPOSE_FAIL("unknown reduction " << op);
}

Tensor GatherNd(const Tensor& params, const Tensor& indices) {
  TRIPOSE_CHECK(indices.dim() >= 1, "GatherNd: indices must have rank >= 1");
  TRIPOSE_CHECK(!indices.is_floating_point(), "GatherNd: indices must be integers");
  const int64_t k = indices.size(-1);
  TRIPOSE_CHECK(k >= 1 && k <= params.dim(), "GatherNd: index depth " << k << " for a rank-" << params.dim() << " tensor");
  const Tensor idx = indices.to(torch::kLong).reshape({-1, k});
  Tensor lin = torch::zeros({idx.size(0)}, idx.options());
  int64_t flat = 1;
  for (int64_t j = 0; j < k; ++j) {
    const int64_t n = params.size(j);
    const Tensor col = idx.select(1, j);
    if (col.numel() > 0) {
      TRIPOSE_CHECK(col.min().item<int64_t>() >= 0 && col.max().item<int64_t>() < n,
                    "GatherNd: an index is out of range for dimension " << j << " of size " << n);
    }
    lin = lin * n + col;
    flat *= n;
  }
  std::vector<int64_t> rest(params.sizes().begin() + k, params.sizes().end());
  std::vector<int64_t> p_shape = {flat};
  p_shape.insert(p_shape.end(), rest.begin(), rest.end());
  std::vector<int64_t> out_shape(indices.sizes().begin(), indices.sizes().end() - 1);
  out_shape.insert(out_shape.end(), rest.begin(), rest.end());
  return params.reshape(p_shape).index_select(0, lin).reshape(out_shape);
}

Tensor MaxPool(const Json& attr, const Tensor& x) {
  TRIPOSE_CHECK(x.dim() == 4, "MaxPool needs NHWC (rank 4)");
  TRIPOSE_CHECK(AttrS(attr, "data_format", "NHWC") == "NHWC", "MaxPool: NHWC only");
  const std::vector<int64_t> k = AttrIList(attr, "ksize"), s = AttrIList(attr, "strides");
  TRIPOSE_CHECK(k.size() == 4 && s.size() == 4 && k[0] == 1 && k[3] == 1 && s[0] == 1 && s[3] == 1,
                "MaxPool: ksize and strides need 4 values, 1 on batch and channels");
  TRIPOSE_CHECK(k[1] > 0 && k[2] > 0 && s[1] > 0 && s[2] > 0, "MaxPool: ksize and strides must be positive");
  const std::string padding = AttrS(attr, "padding", "VALID");
  TRIPOSE_CHECK(padding == "SAME" || padding == "VALID", "MaxPool: padding " << padding << " is not supported");
  Tensor xc = x.permute({0, 3, 1, 2});
  if (padding == "SAME") {
    const auto [pt, pb] = SamePadding(x.size(1), k[1], s[1], 1);
    const auto [pl, pr] = SamePadding(x.size(2), k[2], s[2], 1);
    xc = torch::constant_pad_nd(xc, {pl, pr, pt, pb}, -std::numeric_limits<double>::infinity());
  }
  return torch::max_pool2d(xc, {k[1], k[2]}, {s[1], s[2]}).permute({0, 2, 3, 1});
}

Tensor Select(const Tensor& cond, const Tensor& t, const Tensor& e, bool v2) {
  Tensor c = cond.to(torch::kBool);
  if (!v2 && c.dim() == 1 && t.dim() > 1) {
    TRIPOSE_CHECK(c.size(0) == t.size(0), "Select: a vector condition must match the first dimension");
    std::vector<int64_t> shape(static_cast<size_t>(t.dim()), 1);
    shape[0] = c.size(0);
    c = c.view(shape);
  }
  return torch::where(c, t, e);
}

using Builder = std::function<OpFn(const std::string& op, const Json& attr, const std::vector<Tensor>& consts)>;

template <class F>
Builder Simple(size_t n_inputs, F f) {
  return [n_inputs, f](const std::string& op, const Json&, const std::vector<Tensor>&) -> OpFn {
    return [n_inputs, f, op](const Tensors& in) -> Tensors {
      NeedInputs(in, n_inputs, op);
      return {f(in)};
    };
  };
}

torch::ScalarType TypeAttr(const Json& attr, const std::string& key, const std::string& def) {
  return DtypeFromTf(AttrType(attr, key, def), "attribute " + key);
}

const std::map<std::string, Builder>& OpTable() {
  static const std::map<std::string, Builder> table = [] {
    std::map<std::string, Builder> t;
    for (const char* op : {"Conv2D", "_FusedConv2D", "DepthwiseConv2dNative", "FusedDepthwiseConv2dNative"})
      t[op] = CompileConv;
    // element-wise, binary (NumPy broadcasting, as TensorFlow's)
    t["Add"] = t["AddV2"] = Simple(2, [](const Tensors& in) { return in[0] + in[1]; });
    t["Sub"] = Simple(2, [](const Tensors& in) { return in[0] - in[1]; });
    t["Mul"] = Simple(2, [](const Tensors& in) { return in[0] * in[1]; });
    t["RealDiv"] = Simple(2, [](const Tensors& in) { return torch::div(in[0], in[1]); });
    t["Div"] = Simple(2, [](const Tensors& in) {
      if (in[0].is_floating_point()) return torch::div(in[0], in[1]);
      return torch::div(in[0], in[1], "trunc");
    });
    t["FloorDiv"] = Simple(2, [](const Tensors& in) {
      if (!in[0].is_floating_point() && !in[1].is_floating_point()) {
        TRIPOSE_CHECK(!(in[1] == 0).any().item<bool>(), "FloorDiv: integer division by zero");
      }
      return torch::div(in[0], in[1], "floor");
    });
    t["FloorMod"] = Simple(2, [](const Tensors& in) { return torch::remainder(in[0], in[1]); });
    t["Maximum"] = Simple(2, [](const Tensors& in) { return torch::maximum(in[0], in[1]); });
    t["Minimum"] = Simple(2, [](const Tensors& in) { return torch::minimum(in[0], in[1]); });
    t["SquaredDifference"] = Simple(2, [](const Tensors& in) {
      const Tensor d = in[0] - in[1];
      return d * d;
    });
    t["Pow"] = Simple(2, [](const Tensors& in) { return torch::pow(in[0], in[1]); });
    t["Less"] = Simple(2, [](const Tensors& in) { return torch::lt(in[0], in[1]); });
    t["LessEqual"] = Simple(2, [](const Tensors& in) { return torch::le(in[0], in[1]); });
    t["Greater"] = Simple(2, [](const Tensors& in) { return torch::gt(in[0], in[1]); });
    t["GreaterEqual"] = Simple(2, [](const Tensors& in) { return torch::ge(in[0], in[1]); });
    t["Equal"] = Simple(2, [](const Tensors& in) { return torch::eq(in[0], in[1]); });
    t["NotEqual"] = Simple(2, [](const Tensors& in) { return torch::ne(in[0], in[1]); });
    t["LogicalAnd"] = Simple(2, [](const Tensors& in) { return torch::logical_and(in[0], in[1]); });
    t["LogicalOr"] = Simple(2, [](const Tensors& in) { return torch::logical_or(in[0], in[1]); });
    // element-wise, unary
    t["Identity"] = Simple(1, [](const Tensors& in) { return in[0]; });
    t["Sigmoid"] = Simple(1, [](const Tensors& in) { return torch::sigmoid(in[0]); });
    t["Tanh"] = Simple(1, [](const Tensors& in) { return torch::tanh(in[0]); });
    t["Relu"] = Simple(1, [](const Tensors& in) { return torch::relu(in[0]); });
    t["Relu6"] = Simple(1, [](const Tensors& in) { return torch::clamp(in[0], 0.0, 6.0); });
    t["Elu"] = Simple(1, [](const Tensors& in) { return torch::elu(in[0]); });
    t["Sqrt"] = Simple(1, [](const Tensors& in) { return torch::sqrt(in[0]); });
    t["Rsqrt"] = Simple(1, [](const Tensors& in) { return torch::rsqrt(in[0]); });
    t["Exp"] = Simple(1, [](const Tensors& in) { return torch::exp(in[0]); });
    t["Log"] = Simple(1, [](const Tensors& in) { return torch::log(in[0]); });
    t["Abs"] = Simple(1, [](const Tensors& in) { return torch::abs(in[0]); });
    t["Neg"] = Simple(1, [](const Tensors& in) { return torch::neg(in[0]); });
    t["Square"] = Simple(1, [](const Tensors& in) { return in[0] * in[0]; });
    t["Floor"] = Simple(1, [](const Tensors& in) { return torch::floor(in[0]); });
    t["Ceil"] = Simple(1, [](const Tensors& in) { return torch::ceil(in[0]); });
    t["Round"] = Simple(1, [](const Tensors& in) { return torch::round(in[0]); });
    t["Sign"] = Simple(1, [](const Tensors& in) { return torch::sign(in[0]); });
    t["Reciprocal"] = Simple(1, [](const Tensors& in) { return torch::reciprocal(in[0]); });
    t["LogicalNot"] = Simple(1, [](const Tensors& in) { return torch::logical_not(in[0]); });
    t["AddN"] = [](const std::string& op, const Json&, const std::vector<Tensor>&) -> OpFn {
      return [op](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, op);
        Tensor s = in[0];
        for (size_t i = 1; i < in.size(); ++i) s = s + in[i];
        return {s};
      };
    };
    t["Cast"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const torch::ScalarType to = TypeAttr(attr, "DstT", "DT_FLOAT");
      return [to](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "Cast");
        return {Cast(in[0], to)};
      };
    };
    // shapes
    t["Reshape"] = Simple(2, [](const Tensors& in) { return in[0].reshape(IntList(in[1], "Reshape's shape")); });
    t["ExpandDims"] = Simple(2, [](const Tensors& in) {
      return in[0].unsqueeze(Axis(ScalarInt(in[1], "ExpandDims' axis"), in[0].dim() + 1, "ExpandDims axis"));
    });
    t["Squeeze"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const std::vector<int64_t> dims = AttrIList(attr, "squeeze_dims");
      return [dims](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "Squeeze");
        const Tensor& x = in[0];
        if (dims.empty()) return {x.squeeze()};
        std::vector<int64_t> ds;
        for (int64_t d : dims) ds.push_back(Axis(d, x.dim(), "Squeeze dim"));
        std::vector<int64_t> shape;
        for (int64_t d = 0; d < x.dim(); ++d) {
          if (std::find(ds.begin(), ds.end(), d) != ds.end()) {
            TRIPOSE_CHECK(x.size(d) == 1, "Squeeze: dimension " << d << " has size " << x.size(d));
          } else {
            shape.push_back(x.size(d));
          }
        }
        return {x.reshape(shape)};
      };
    };
    t["Pack"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const int64_t axis = AttrI(attr, "axis", 0);
      return [axis](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "Pack");
        return {torch::stack(in, Axis(axis, in[0].dim() + 1, "Pack axis"))};
      };
    };
    t["Unpack"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const int64_t axis = AttrI(attr, "axis", 0);
      return [axis](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "Unpack");
        return torch::unbind(in[0], Axis(axis, in[0].dim(), "Unpack axis"));
      };
    };
    t["ConcatV2"] = Simple(2, [](const Tensors& in) {
      const Tensors parts(in.begin(), in.end() - 1);
      return torch::cat(parts, Axis(ScalarInt(in.back(), "ConcatV2's axis"), parts[0].dim(), "ConcatV2 axis"));
    });
    t["Transpose"] = Simple(2, [](const Tensors& in) { return in[0].permute(IntList(in[1], "Transpose's perm")); });
    t["Tile"] = Simple(2, [](const Tensors& in) {
      const std::vector<int64_t> m = IntList(in[1], "Tile's multiples");
      TRIPOSE_CHECK(static_cast<int64_t>(m.size()) == in[0].dim(), "Tile: " << m.size() << " multiples for rank "
                                                                          << in[0].dim());
      std::vector<int64_t> shape;
      for (size_t d = 0; d < m.size(); ++d) shape.push_back(in[0].size(static_cast<int64_t>(d)) * std::max<int64_t>(m[d], 0));
      for (int64_t v : m) TRIPOSE_CHECK(v >= 0 && v <= kMaxMadeElements, "Tile: multiple " << v);
      CheckMadeSize(shape, "Tile");
      return in[0].repeat(m);
    });
    t["Shape"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const torch::ScalarType to = TypeAttr(attr, "out_type", "DT_INT32");
      return [to](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "Shape");
        const auto s = in[0].sizes();
        return {torch::tensor(std::vector<int64_t>(s.begin(), s.end()), torch::kLong).to(to)};
      };
    };
    t["Size"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const torch::ScalarType to = TypeAttr(attr, "out_type", "DT_INT32");
      return [to](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "Size");
        return {torch::scalar_tensor(in[0].numel(), torch::kLong).to(to)};
      };
    };
    t["Fill"] = Simple(2, [](const Tensors& in) {
      TRIPOSE_CHECK(in[1].numel() == 1, "Fill: the value must be a scalar");
      const std::vector<int64_t> dims = IntList(in[0], "Fill's dims");
      CheckMadeSize(dims, "Fill");
      return torch::full(dims, in[1].reshape({}).item(), in[1].options());
    });
    t["Range"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const torch::ScalarType to = TypeAttr(attr, "Tidx", "DT_INT32");
      return [to](const Tensors& in) -> Tensors {
        NeedInputs(in, 3, "Range");
        const double a = in[0].to(torch::kDouble).reshape({}).item<double>();
        const double b = in[1].to(torch::kDouble).reshape({}).item<double>();
        const double d = in[2].to(torch::kDouble).reshape({}).item<double>();
        TRIPOSE_CHECK(d != 0 && std::isfinite(a) && std::isfinite(b) && std::isfinite(d), "Range: bad start/limit/delta");
        const double n = std::ceil((b - a) / d);
        TRIPOSE_CHECK(n <= double(kMaxMadeElements), "Range: too many values");
        const int64_t count = std::max<int64_t>(0, static_cast<int64_t>(n));
        return {(torch::arange(count, torch::kDouble) * d + a).to(to).to(in[0].device())};
      };
    };
    t["GatherNd"] = Simple(2, [](const Tensors& in) { return GatherNd(in[0], in[1]); });
    t["GatherV2"] = Simple(3, [](const Tensors& in) {
      const int64_t axis = Axis(ScalarInt(in[2], "GatherV2's axis"), in[0].dim(), "GatherV2 axis");
      const Tensor idx = in[1].to(torch::kLong);
      if (idx.numel() > 0) {
        TRIPOSE_CHECK(idx.min().item<int64_t>() >= 0 && idx.max().item<int64_t>() < in[0].size(axis),
                      "GatherV2: an index is out of range");
      }
      std::vector<int64_t> shape(in[0].sizes().begin(), in[0].sizes().begin() + axis);
      shape.insert(shape.end(), idx.sizes().begin(), idx.sizes().end());
      shape.insert(shape.end(), in[0].sizes().begin() + axis + 1, in[0].sizes().end());
      return in[0].index_select(axis, idx.reshape({-1})).reshape(shape);
    });
    t["Select"] = Simple(3, [](const Tensors& in) { return Select(in[0], in[1], in[2], false); });
    t["SelectV2"] = Simple(3, [](const Tensors& in) { return Select(in[0], in[1], in[2], true); });
    t["StridedSlice"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const int64_t bm = AttrI(attr, "begin_mask", 0), em = AttrI(attr, "end_mask", 0),
                    elm = AttrI(attr, "ellipsis_mask", 0), nm = AttrI(attr, "new_axis_mask", 0),
                    sm = AttrI(attr, "shrink_axis_mask", 0);
      return [=](const Tensors& in) -> Tensors {
        NeedInputs(in, 4, "StridedSlice");
        return {StridedSlice(in[0], IntList(in[1], "StridedSlice's begin"), IntList(in[2], "StridedSlice's end"),
                             IntList(in[3], "StridedSlice's strides"), bm, em, elm, nm, sm)};
      };
    };
    t["Split"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const int64_t n = AttrI(attr, "num_split", 1);
      TRIPOSE_CHECK(n >= 1, "Split: num_split must be >= 1");
      return [n](const Tensors& in) -> Tensors {
        NeedInputs(in, 2, "Split");
        const Tensor& x = in[1];
        const int64_t axis = Axis(ScalarInt(in[0], "Split's axis"), x.dim(), "Split axis");
        TRIPOSE_CHECK(x.size(axis) % n == 0, "Split: size " << x.size(axis) << " is not divisible by " << n);
        return torch::split(x, x.size(axis) / n, axis);
      };
    };
    // reductions
    for (const char* op : {"Sum", "Mean", "Prod", "Max", "Min", "All", "Any"}) {
      t[op] = [](const std::string& op, const Json& attr, const std::vector<Tensor>&) -> OpFn {
        const bool keep = AttrB(attr, "keep_dims", false);
        return [op, keep](const Tensors& in) -> Tensors {
          NeedInputs(in, 2, op);
          return {ReduceOver(in[0], in[1], keep, op)};
        };
      };
    }
    t["ArgMax"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const torch::ScalarType to = TypeAttr(attr, "output_type", "DT_INT64");
      return [to](const Tensors& in) -> Tensors {
        NeedInputs(in, 2, "ArgMax");
        const int64_t axis = Axis(ScalarInt(in[1], "ArgMax's axis"), in[0].dim(), "ArgMax axis");
        TRIPOSE_CHECK(in[0].size(axis) > 0, "ArgMax over an empty dimension");
        return {torch::argmax(in[0], axis).to(to)};
      };
    };
    t["TopKV2"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const bool sorted = AttrB(attr, "sorted", true);
      return [sorted](const Tensors& in) -> Tensors {
        NeedInputs(in, 2, "TopKV2");
        const int64_t k = ScalarInt(in[1], "TopKV2's k");
        TRIPOSE_CHECK(in[0].dim() >= 1 && k >= 0 && k <= in[0].size(-1),
                      "TopKV2: k = " << k << " for a last dimension of " << (in[0].dim() ? in[0].size(-1) : 0));
        auto [v, i] = torch::topk(in[0], k, -1, true, sorted);
        return {v, i.to(torch::kInt)};
      };
    };
    t["MaxPool"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      MaxPool(attr, torch::zeros({1, 1, 1, 1}));  // checks the attributes at load time
      return [attr](const Tensors& in) -> Tensors {
        NeedInputs(in, 1, "MaxPool");
        return {MaxPool(attr, in[0])};
      };
    };
    t["ResizeBilinear"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const bool ac = AttrB(attr, "align_corners", false), hp = AttrB(attr, "half_pixel_centers", false);
      TRIPOSE_CHECK(!(ac && hp), "ResizeBilinear: align_corners and half_pixel_centers together");
      return [ac, hp](const Tensors& in) -> Tensors {
        NeedInputs(in, 2, "ResizeBilinear");
        const std::vector<int64_t> s = IntList(in[1], "ResizeBilinear's size");
        TRIPOSE_CHECK(s.size() == 2, "ResizeBilinear: size needs 2 values");
        return {ResizeBilinear(in[0], s[0], s[1], ac, hp)};
      };
    };
    t["Softmax"] = Simple(1, [](const Tensors& in) { return torch::softmax(in[0], -1); });
    t["MatMul"] = [](const std::string&, const Json& attr, const std::vector<Tensor>&) -> OpFn {
      const bool ta = AttrB(attr, "transpose_a", false), tb = AttrB(attr, "transpose_b", false);
      return [ta, tb](const Tensors& in) -> Tensors {
        NeedInputs(in, 2, "MatMul");
        TRIPOSE_CHECK(in[0].dim() == 2 && in[1].dim() == 2, "MatMul needs matrices");
        return {torch::matmul(ta ? in[0].t() : in[0], tb ? in[1].t() : in[1])};
      };
    };
    t["Pad"] = Simple(2, [](const Tensors& in) {
      const std::vector<int64_t> p = IntList(in[1].reshape({-1}), "Pad's paddings");
      TRIPOSE_CHECK(static_cast<int64_t>(p.size()) == 2 * in[0].dim(), "Pad: paddings must be (rank, 2)");
      std::vector<int64_t> tp, shape;  // tp: last dimension first
      for (int64_t d = in[0].dim() - 1; d >= 0; --d) {
        TRIPOSE_CHECK(p[2 * d] >= 0 && p[2 * d + 1] >= 0 && p[2 * d] <= kMaxMadeElements &&
                          p[2 * d + 1] <= kMaxMadeElements,
                      "Pad: padding out of range");
        tp.push_back(p[2 * d]);
        tp.push_back(p[2 * d + 1]);
        shape.push_back(in[0].size(d) + p[2 * d] + p[2 * d + 1]);
      }
      CheckMadeSize(shape, "Pad");
      return torch::constant_pad_nd(in[0], tp, 0.0);
    });
    return t;
  }();
  return table;
}

OpFn Compile(const std::string& op, const Json& attr, const std::vector<Tensor>& consts) {
  const auto& table = OpTable();
  auto it = table.find(op);
  TRIPOSE_CHECK(it != table.end(), "op " << op << " is not supported (supported: the " << table.size()
                                         << " ops of SupportedOps(), docs/detect.md)");
  return it->second(op, attr, consts);
}

// ---- weights ------------------------------------------------------------------

int64_t DtypeBytes(const std::string& dt) {
  if (dt == "float32" || dt == "int32") return 4;
  if (dt == "float16" || dt == "uint16") return 2;
  if (dt == "uint8" || dt == "bool") return 1;
  return 0;
}

Tensor DecodeWeight(const Json& w, const char* bytes, int64_t n_bytes, const std::vector<int64_t>& shape,
                    int64_t count, const std::string& where) {
  const std::string dtype = w.value("dtype", std::string("float32"));
  const Json* q = w.contains("quantization") ? &w["quantization"] : nullptr;
  auto copy = [&](torch::ScalarType t) {
    Tensor x = torch::empty({count}, t);
    if (n_bytes) std::memcpy(x.data_ptr(), bytes, static_cast<size_t>(n_bytes));
    return x;
  };
  Tensor out;
  if (q) {
    const std::string qd = q->value("dtype", std::string());
    TRIPOSE_CHECK(dtype == "float32" || dtype == "int32", where << ": quantised " << dtype << " is not supported");
    if (qd == "float16") {
      out = copy(torch::kHalf).to(torch::kFloat);
    } else if (qd == "uint8" || qd == "uint16") {
      TRIPOSE_CHECK(q->contains("scale") && (*q)["scale"].is_number() && q->contains("min") && (*q)["min"].is_number(),
                    where << ": " << qd << " quantisation needs a numeric scale and min");
      Tensor raw = qd == "uint8" ? copy(torch::kByte).to(torch::kFloat)
                                 : copy(torch::kShort).to(torch::kInt).bitwise_and(0xffff).to(torch::kFloat);
      out = raw * (*q)["scale"].get<double>() + (*q)["min"].get<double>();
    } else {
      TRIPOSE_FAIL(where << ": quantisation dtype \"" << qd << "\" is not supported (float16, uint8, uint16)");
    }
    if (dtype == "int32") out = torch::round(out).to(torch::kInt);
  } else if (dtype == "float32") {
    out = copy(torch::kFloat);
  } else if (dtype == "int32") {
    out = copy(torch::kInt);
  } else if (dtype == "bool") {
    out = copy(torch::kByte).ne(0);
  } else {
    TRIPOSE_FAIL(where << ": weight dtype \"" << dtype << "\" is not supported (float32, int32, bool)");
  }
  return out.reshape(shape);
}

struct NodeInput {
  int node = -1;
  int output = 0;
};

// "name", "name:1", "^name" (control; dropped by the caller).
std::pair<std::string, int> SplitInputName(const std::string& s) {
  const size_t c = s.rfind(':');
  if (c != std::string::npos && c + 1 < s.size() &&
      std::all_of(s.begin() + static_cast<long>(c) + 1, s.end(), [](char ch) { return ch >= '0' && ch <= '9'; }) &&
      s.size() - c - 1 <= 6) {
    return {s.substr(0, c), std::stoi(s.substr(c + 1))};
  }
  return {s, 0};
}

}  // namespace

torch::ScalarType DtypeFromTf(const std::string& dt, const std::string& where) {
  if (dt == "DT_FLOAT") return torch::kFloat;
  if (dt == "DT_INT32") return torch::kInt;
  if (dt == "DT_INT64") return torch::kLong;
  if (dt == "DT_BOOL") return torch::kBool;
  if (dt == "DT_HALF") return torch::kHalf;
  if (dt == "DT_DOUBLE") return torch::kDouble;
  if (dt == "DT_UINT8") return torch::kByte;
  TRIPOSE_FAIL(where << ": dtype " << dt << " is not supported");
}

const std::vector<std::string>& SupportedOps() {
  static const std::vector<std::string> ops = [] {
    std::vector<std::string> v = {"Const", "Placeholder", "NoOp"};
    for (const auto& [k, b] : OpTable()) v.push_back(k);
    std::sort(v.begin(), v.end());
    return v;
  }();
  return ops;
}

bool IsSupportedOp(const std::string& op) {
  const auto& v = SupportedOps();
  return std::binary_search(v.begin(), v.end(), op);
}

std::vector<torch::Tensor> RunOp(const std::string& op, const Json& attr, const std::vector<torch::Tensor>& inputs) {
  torch::NoGradGuard no_grad;
  const OpFn f = Compile(op, attr, {});
  try {
    return f(inputs);
  } catch (const c10::Error& e) {
    TRIPOSE_FAIL(op << ": " << e.what_without_backtrace());
  }
}

struct GraphModel::Impl {
  std::string where;
  torch::Device device = torch::kCPU;
  struct Node {
    std::string name, op;
    std::vector<NodeInput> inputs;
    OpFn fn;
    Tensor value;   // Const
    int input_slot = -1;  // Placeholder: index into the inputs
  };
  std::vector<Node> nodes;
  std::vector<int> order;                // nodes to run, topologically sorted
  std::vector<std::vector<int>> frees;   // per order position: values no longer needed after it
  std::vector<NodeInput> outputs;
  std::vector<std::string> input_names, output_names;
  std::vector<std::vector<int64_t>> input_shapes;
  std::vector<torch::ScalarType> input_types;
  int64_t weight_bytes = 0;
};

GraphModel GraphModel::Load(const std::string& model_json, const torch::Device& device, const GraphModelLimits& limits) {
  TRIPOSE_CHECK(PathExists(model_json), model_json << ": no such model file (a TensorFlow.js model.json)");
  const std::string dir = DirName(model_json);
  const std::string text = ReadFile(model_json, 64 << 20);
  return Parse(
      text,
      [&](const std::string& rel) {
        TRIPOSE_CHECK(rel.find("..") == std::string::npos && !rel.empty() && rel[0] != '/',
                      model_json << ": weight shard path \"" << rel << "\" leaves the model's folder");
        const std::string p = JoinPath(dir, rel);
        TRIPOSE_CHECK(PathExists(p), model_json << ": weight shard " << p << " is missing");
        return ReadFile(p, limits.max_weight_bytes);
      },
      model_json, device, limits);
}

GraphModel GraphModel::Parse(const std::string& json_text, const ShardReader& read_shard, const std::string& where,
                             const torch::Device& device, const GraphModelLimits& limits) {
  torch::NoGradGuard no_grad;
  auto impl = std::make_shared<Impl>();
  impl->where = where;
  impl->device = device;
  const Json doc = ParseJson(json_text, where);
  TRIPOSE_CHECK(doc.is_object(), where << ": not a TensorFlow.js model (a JSON object)");
  if (doc.contains("format")) {
    TRIPOSE_CHECK(doc["format"].is_string() && doc["format"].get<std::string>() == "graph-model",
                  where << ": format " << doc["format"].dump() << " is not \"graph-model\" (a Layers model is not read)");
  }
  TRIPOSE_CHECK(doc.contains("modelTopology") && doc["modelTopology"].is_object() &&
                    doc["modelTopology"].contains("node") && doc["modelTopology"]["node"].is_array(),
                where << ": no modelTopology.node list");
  const Json& jnodes = doc["modelTopology"]["node"];
  TRIPOSE_CHECK(static_cast<int64_t>(jnodes.size()) <= limits.max_nodes, where << ": too many nodes");

  // Weights.
  std::unordered_map<std::string, Tensor> weights;
  TRIPOSE_CHECK(doc.contains("weightsManifest") && doc["weightsManifest"].is_array(), where << ": no weightsManifest");
  for (const Json& group : doc["weightsManifest"]) {
    TRIPOSE_CHECK(group.is_object() && group.contains("paths") && group["paths"].is_array() &&
                      group.contains("weights") && group["weights"].is_array(),
                  where << ": a weightsManifest group lacks paths or weights");
    std::string bytes;
    for (const Json& p : group["paths"]) {
      TRIPOSE_CHECK(p.is_string(), where << ": a shard path is not a string");
      bytes += read_shard(p.get<std::string>());
      TRIPOSE_CHECK(static_cast<int64_t>(bytes.size()) <= limits.max_weight_bytes,
                    where << ": the shards exceed " << limits.max_weight_bytes << " bytes");
    }
    impl->weight_bytes += static_cast<int64_t>(bytes.size());
    int64_t offset = 0;
    for (const Json& w : group["weights"]) {
      TRIPOSE_CHECK(w.is_object() && w.contains("name") && w["name"].is_string() && w.contains("shape") &&
                        w["shape"].is_array(),
                    where << ": a weight lacks its name or shape");
      const std::string name = w["name"].get<std::string>();
      const std::string wwhere = where + ": weight " + name;
      std::vector<int64_t> shape;
      int64_t count = 1;
      for (const Json& d : w["shape"]) {
        TRIPOSE_CHECK(d.is_number_integer() && d.get<int64_t>() >= 0, wwhere << ": bad dimension " << d.dump());
        const int64_t v = d.get<int64_t>();
        TRIPOSE_CHECK(v == 0 || count <= limits.max_tensor_elements / v, wwhere << ": too many elements");
        count *= v;
        shape.push_back(v);
      }
      TRIPOSE_CHECK(shape.size() <= 8, wwhere << ": rank " << shape.size());
      std::string dt = w.value("dtype", std::string("float32"));
      if (w.contains("quantization")) {
        TRIPOSE_CHECK(w["quantization"].is_object() && w["quantization"].contains("dtype") &&
                          w["quantization"]["dtype"].is_string(),
                      wwhere << ": quantization lacks its dtype");
        dt = w["quantization"]["dtype"].get<std::string>();
      }
      const int64_t eb = DtypeBytes(dt);
      TRIPOSE_CHECK(eb > 0, wwhere << ": dtype \"" << dt << "\" is not supported");
      const int64_t n_bytes = count * eb;
      TRIPOSE_CHECK(offset + n_bytes <= static_cast<int64_t>(bytes.size()),
                    wwhere << ": the shards end at byte " << bytes.size() << ", the manifest needs "
                           << offset + n_bytes << " (a shard is missing or short)");
      weights[name] = DecodeWeight(w, bytes.data() + offset, n_bytes, shape, count, wwhere).to(device);
      offset += n_bytes;
    }
    TRIPOSE_CHECK(offset == static_cast<int64_t>(bytes.size()),
                  where << ": the shards hold " << bytes.size() << " bytes, the manifest's weights " << offset);
  }

  // Nodes.
  std::unordered_map<std::string, int> index;
  std::vector<std::vector<std::string>> input_names(jnodes.size());
  for (size_t i = 0; i < jnodes.size(); ++i) {
    const Json& n = jnodes[i];
    TRIPOSE_CHECK(n.is_object() && n.contains("name") && n["name"].is_string() && n.contains("op") && n["op"].is_string(),
                  where << ": node " << i << " lacks its name or op");
    Impl::Node node;
    node.name = n["name"].get<std::string>();
    node.op = n["op"].get<std::string>();
    TRIPOSE_CHECK(index.emplace(node.name, static_cast<int>(i)).second, where << ": two nodes named " << node.name);
    if (n.contains("input")) {
      TRIPOSE_CHECK(n["input"].is_array(), where << ": node " << node.name << ": input is not a list");
      for (const Json& s : n["input"]) {
        TRIPOSE_CHECK(s.is_string(), where << ": node " << node.name << ": an input is not a string");
        const std::string v = s.get<std::string>();
        if (!v.empty() && v[0] == '^') continue;  // control dependency
        input_names[i].push_back(v);
      }
    }
    impl->nodes.push_back(std::move(node));
  }
  std::vector<std::string> unsupported;
  for (size_t i = 0; i < jnodes.size(); ++i) {
    Impl::Node& node = impl->nodes[i];
    for (const std::string& s : input_names[i]) {
      auto [name, out] = SplitInputName(s);
      auto it = index.find(name);
      TRIPOSE_CHECK(it != index.end(), where << ": node " << node.name << " reads \"" << s << "\", which is no node");
      node.inputs.push_back({it->second, out});
    }
    if (!IsSupportedOp(node.op) && std::find(unsupported.begin(), unsupported.end(), node.op) == unsupported.end())
      unsupported.push_back(node.op);
  }
  if (!unsupported.empty()) {
    std::ostringstream os;
    for (size_t i = 0; i < unsupported.size(); ++i) os << (i ? ", " : "") << unsupported[i];
    TRIPOSE_FAIL(where << ": ops not supported by TriPose's TensorFlow.js loader: " << os.str()
                       << " (docs/detect.md lists the supported ops)");
  }

  // Signature.
  auto parse_ref = [&](const std::string& s) {
    auto [name, out] = SplitInputName(s);
    auto it = index.find(name);
    TRIPOSE_CHECK(it != index.end(), where << ": the signature names \"" << s << "\", which is no node");
    return NodeInput{it->second, out};
  };
  const Json* sig = doc.contains("signature") && doc["signature"].is_object() ? &doc["signature"] : nullptr;
  std::vector<NodeInput> sig_inputs;
  if (sig && sig->contains("inputs") && (*sig)["inputs"].is_object()) {
    for (const auto& [key, v] : (*sig)["inputs"].items()) {
      TRIPOSE_CHECK(v.is_object(), where << ": signature input " << key << " is not an object");
      const std::string nm = v.contains("name") && v["name"].is_string() ? v["name"].get<std::string>() : key;
      sig_inputs.push_back(parse_ref(nm));
      impl->input_names.push_back(nm);
    }
  } else {
    for (size_t i = 0; i < impl->nodes.size(); ++i)
      if (impl->nodes[i].op == "Placeholder") {
        sig_inputs.push_back({static_cast<int>(i), 0});
        impl->input_names.push_back(impl->nodes[i].name);
      }
  }
  for (size_t k = 0; k < sig_inputs.size(); ++k) {
    Impl::Node& node = impl->nodes[static_cast<size_t>(sig_inputs[k].node)];
    TRIPOSE_CHECK(node.op == "Placeholder", where << ": input " << impl->input_names[k] << " is a " << node.op
                                                  << " node, not a Placeholder");
    node.input_slot = static_cast<int>(k);
    const Json& attr = jnodes[static_cast<size_t>(sig_inputs[k].node)].value("attr", Json::object());
    impl->input_types.push_back(DtypeFromTf(AttrType(attr, "dtype", "DT_FLOAT"), where + ": input " + node.name));
    std::vector<int64_t> shape;
    const Json* s = Attr(attr, "shape");
    if (s && s->is_object() && s->contains("shape") && (*s)["shape"].is_object() && (*s)["shape"].contains("dim") &&
        (*s)["shape"]["dim"].is_array()) {
      for (const Json& d : (*s)["shape"]["dim"])
        shape.push_back(d.is_object() && d.contains("size") ? JsonInt(d["size"], where + ": input shape") : -1);
    }
    impl->input_shapes.push_back(shape);
  }
  if (sig && sig->contains("outputs") && (*sig)["outputs"].is_object()) {
    for (const auto& [key, v] : (*sig)["outputs"].items()) {
      TRIPOSE_CHECK(v.is_object(), where << ": signature output " << key << " is not an object");
      const std::string nm = v.contains("name") && v["name"].is_string() ? v["name"].get<std::string>() : key;
      impl->outputs.push_back(parse_ref(nm));
      impl->output_names.push_back(nm);
    }
  } else {
    std::vector<bool> consumed(impl->nodes.size(), false);
    for (const auto& n : impl->nodes)
      for (const NodeInput& in : n.inputs) consumed[static_cast<size_t>(in.node)] = true;
    for (size_t i = 0; i < impl->nodes.size(); ++i)
      if (!consumed[i] && impl->nodes[i].op != "Const" && impl->nodes[i].op != "NoOp") {
        impl->outputs.push_back({static_cast<int>(i), 0});
        impl->output_names.push_back(impl->nodes[i].name);
      }
  }
  TRIPOSE_CHECK(!impl->outputs.empty(), where << ": the graph has no output");

  // Topological order of what the outputs need (iterative DFS; a cycle is an error).
  std::vector<int> state(impl->nodes.size(), 0);  // 0 new, 1 on the stack, 2 done
  for (const NodeInput& o : impl->outputs) {
    std::vector<std::pair<int, size_t>> stack = {{o.node, 0}};
    while (!stack.empty()) {
      auto& [v, k] = stack.back();
      if (k == 0) {
        if (state[static_cast<size_t>(v)] == 2) {
          stack.pop_back();
          continue;
        }
        state[static_cast<size_t>(v)] = 1;
      }
      const auto& ins = impl->nodes[static_cast<size_t>(v)].inputs;
      if (k < ins.size()) {
        const int u = ins[k++].node;
        TRIPOSE_CHECK(state[static_cast<size_t>(u)] != 1, where << ": the graph has a cycle through node "
                                                                << impl->nodes[static_cast<size_t>(u)].name);
        if (state[static_cast<size_t>(u)] == 0) stack.push_back({u, 0});
        continue;
      }
      state[static_cast<size_t>(v)] = 2;
      impl->order.push_back(v);
      stack.pop_back();
    }
  }

  // Compile what runs: constants first, so that the convolutions prepare their filters.
  for (int v : impl->order) {
    Impl::Node& node = impl->nodes[static_cast<size_t>(v)];
    if (node.op == "Const") {
      auto it = weights.find(node.name);
      TRIPOSE_CHECK(it != weights.end(), where << ": Const node " << node.name << " has no weight in the manifest");
      node.value = it->second;
    }
  }
  for (int v : impl->order) {
    Impl::Node& node = impl->nodes[static_cast<size_t>(v)];
    if (node.op == "Const" || node.op == "Placeholder" || node.op == "NoOp") continue;
    TRIPOSE_CHECK(node.op != "Placeholder" || node.input_slot >= 0, where << ": Placeholder " << node.name
                                                                          << " is not a signature input");
    std::vector<Tensor> consts;
    for (const NodeInput& in : node.inputs) {
      const Impl::Node& src = impl->nodes[static_cast<size_t>(in.node)];
      consts.push_back(src.op == "Const" && in.output == 0 ? src.value : Tensor());
    }
    const Json& attr = jnodes[static_cast<size_t>(v)].value("attr", Json::object());
    try {
      node.fn = Compile(node.op, attr, consts);
    } catch (const Error& e) {
      TRIPOSE_FAIL(where << ": node " << node.name << " (" << node.op << "): " << e.what());
    } catch (const c10::Error& e) {
      TRIPOSE_FAIL(where << ": node " << node.name << " (" << node.op << "): " << e.what_without_backtrace());
    }
  }
  for (int v : impl->order) {
    const Impl::Node& node = impl->nodes[static_cast<size_t>(v)];
    TRIPOSE_CHECK(node.op != "Placeholder" || node.input_slot >= 0,
                  where << ": Placeholder " << node.name << " is needed but is not a signature input");
  }
  // When each non-constant value can be dropped during a run.
  std::vector<int> last_use(impl->nodes.size(), -1);
  for (size_t p = 0; p < impl->order.size(); ++p)
    for (const NodeInput& in : impl->nodes[static_cast<size_t>(impl->order[p])].inputs)
      last_use[static_cast<size_t>(in.node)] = static_cast<int>(p);
  for (const NodeInput& o : impl->outputs) last_use[static_cast<size_t>(o.node)] = static_cast<int>(impl->order.size());
  impl->frees.assign(impl->order.size(), {});
  for (size_t i = 0; i < impl->nodes.size(); ++i)
    if (last_use[i] >= 0 && last_use[i] < static_cast<int>(impl->order.size()) && impl->nodes[i].op != "Const")
      impl->frees[static_cast<size_t>(last_use[i])].push_back(static_cast<int>(i));
  GraphModel m;
  m.impl_ = impl;
  return m;
}

std::vector<torch::Tensor> GraphModel::Run(const std::vector<torch::Tensor>& inputs) const {
  const Impl& g = *impl_;
  TRIPOSE_CHECK(inputs.size() == g.input_names.size(),
                g.where << ": " << inputs.size() << " inputs given, the model takes " << g.input_names.size());
  for (size_t k = 0; k < inputs.size(); ++k) {
    TRIPOSE_CHECK(inputs[k].defined(), g.where << ": input " << g.input_names[k] << " is undefined");
    TRIPOSE_CHECK(inputs[k].scalar_type() == g.input_types[k],
                  g.where << ": input " << g.input_names[k] << " must be " << c10::toString(g.input_types[k]) << ", not "
                          << c10::toString(inputs[k].scalar_type()));
    const auto& s = g.input_shapes[k];
    bool ok = s.empty() || static_cast<int64_t>(s.size()) == inputs[k].dim();
    for (size_t d = 0; ok && d < s.size(); ++d) ok = s[d] < 0 || s[d] == inputs[k].size(static_cast<int64_t>(d));
    if (!ok) {
      std::ostringstream want;
      for (size_t d = 0; d < s.size(); ++d) want << (d ? "x" : "") << (s[d] < 0 ? std::string("?") : std::to_string(s[d]));
      TRIPOSE_FAIL(g.where << ": input " << g.input_names[k] << " must be " << want.str() << ", not "
                           << inputs[k].sizes());
    }
  }
  torch::NoGradGuard no_grad;
  std::vector<Tensors> values(g.nodes.size());
  for (size_t p = 0; p < g.order.size(); ++p) {
    const int v = g.order[p];
    const Impl::Node& node = g.nodes[static_cast<size_t>(v)];
    if (node.op == "Const") {
      values[static_cast<size_t>(v)] = {node.value};
    } else if (node.op == "Placeholder") {
      values[static_cast<size_t>(v)] = {inputs[static_cast<size_t>(node.input_slot)].to(g.device)};
    } else if (node.op == "NoOp") {
      values[static_cast<size_t>(v)] = {};
    } else {
      Tensors in;
      in.reserve(node.inputs.size());
      for (const NodeInput& x : node.inputs) {
        const Tensors& src = values[static_cast<size_t>(x.node)];
        TRIPOSE_CHECK(x.output >= 0 && x.output < static_cast<int>(src.size()),
                      g.where << ": node " << node.name << " reads output " << x.output << " of "
                              << g.nodes[static_cast<size_t>(x.node)].name << ", which has " << src.size());
        in.push_back(src[static_cast<size_t>(x.output)]);
      }
      try {
        values[static_cast<size_t>(v)] = node.fn(in);
      } catch (const Error& e) {
        TRIPOSE_FAIL(g.where << ": node " << node.name << " (" << node.op << "): " << e.what());
      } catch (const c10::Error& e) {
        TRIPOSE_FAIL(g.where << ": node " << node.name << " (" << node.op << "): " << e.what_without_backtrace());
      }
    }
    for (int f : g.frees[p]) values[static_cast<size_t>(f)].clear();
  }
  std::vector<torch::Tensor> out;
  for (const NodeInput& o : g.outputs) {
    const Tensors& src = values[static_cast<size_t>(o.node)];
    TRIPOSE_CHECK(o.output < static_cast<int>(src.size()), g.where << ": output " << g.nodes[static_cast<size_t>(o.node)].name
                                                                   << ":" << o.output << " does not exist");
    out.push_back(src[static_cast<size_t>(o.output)]);
  }
  return out;
}

const std::vector<std::string>& GraphModel::InputNames() const { return impl_->input_names; }
const std::vector<std::vector<int64_t>>& GraphModel::InputShapes() const { return impl_->input_shapes; }
const std::vector<torch::ScalarType>& GraphModel::InputTypes() const { return impl_->input_types; }
const std::vector<std::string>& GraphModel::OutputNames() const { return impl_->output_names; }
int64_t GraphModel::WeightBytes() const { return impl_->weight_bytes; }
int64_t GraphModel::NodeCount() const { return static_cast<int64_t>(impl_->nodes.size()); }
const torch::Device& GraphModel::Device() const { return impl_->device; }

std::vector<std::string> GraphModel::Ops() const {
  std::set<std::string> s;
  for (const auto& n : impl_->nodes) s.insert(n.op);
  return std::vector<std::string>(s.begin(), s.end());
}

}  // namespace tripose::tfjs
