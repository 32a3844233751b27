#include "tripose/learn/models.h"

#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <limits>
#include <type_traits>

#include "tripose/core/error.h"
#include "tripose/learn/threading.h"

namespace tripose {

void GruLifterOptions::Check() const {
  TRIPOSE_CHECK(hidden() >= 1, "GruLifterOptions.hidden: expected >= 1, got " << hidden());
  TRIPOSE_CHECK(gru_layers() >= 1, "GruLifterOptions.gru_layers: expected >= 1, got " << gru_layers());
  TRIPOSE_CHECK(fc_width() >= 1, "GruLifterOptions.fc_width: expected >= 1, got " << fc_width());
  TRIPOSE_CHECK(num_blocks() >= 0, "GruLifterOptions.num_blocks: expected >= 0, got " << num_blocks());
  TRIPOSE_CHECK(num_joints() >= 1, "GruLifterOptions.num_joints: expected >= 1, got " << num_joints());
  TRIPOSE_CHECK(input_channels() >= 1, "GruLifterOptions.input_channels: expected >= 1, got " << input_channels());
  TRIPOSE_CHECK(window() >= 1, "GruLifterOptions.window: expected >= 1, got " << window());
}

void TcnLifterOptions::Check() const {
  TRIPOSE_CHECK(!filter_widths().empty(), "TcnLifterOptions.filter_widths: expected at least one width");
  for (int64_t w : filter_widths())
    TRIPOSE_CHECK(w >= 1 && w % 2 == 1, "TcnLifterOptions.filter_widths: expected odd widths >= 1, got " << w);
  TRIPOSE_CHECK(channels() >= 1, "TcnLifterOptions.channels: expected >= 1, got " << channels());
  TRIPOSE_CHECK(dropout() >= 0.0 && dropout() < 1.0, "TcnLifterOptions.dropout: expected in [0, 1), got " << dropout());
  TRIPOSE_CHECK(num_joints() >= 1, "TcnLifterOptions.num_joints: expected >= 1, got " << num_joints());
  TRIPOSE_CHECK(input_channels() >= 1, "TcnLifterOptions.input_channels: expected >= 1, got " << input_channels());
}

int64_t CountParameters(const torch::nn::Module& module) {
  int64_t n = 0;
  for (const auto& p : module.parameters()) n += p.numel();
  return n;
}

// ---------------------------------------------------------------- GRUA

GruLifterImpl::GruLifterImpl(const GruLifterOptions& options) : options_(options) {
  options_.Check();
  const int64_t in = options_.num_joints() * options_.input_channels();
  gru = register_module(
      "gru",
      torch::nn::GRU(torch::nn::GRUOptions(in, options_.hidden()).num_layers(options_.gru_layers()).batch_first(true)));
  fc_in = register_module("fc_in", torch::nn::Linear(2 * options_.hidden(), options_.fc_width()));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < 2 * options_.num_blocks(); ++i)
    blocks->push_back(torch::nn::Linear(options_.fc_width(), options_.fc_width()));
  fc_out = register_module("fc_out", torch::nn::Linear(options_.fc_width(), options_.num_joints() * 3));
}

namespace {

// (B, T, J, C) or (B, T, J*C) -> (B, T, J*C), checking the sizes.
torch::Tensor FlattenWindow(const torch::Tensor& x, int64_t joints, int64_t channels, const char* who) {
  const int64_t in = joints * channels;
  if (x.dim() == 4) {
    TRIPOSE_CHECK(x.size(2) == joints && x.size(3) == channels,
                  who << ": expected input (B, T, " << joints << ", " << channels << "), got " << x.sizes());
    return x.reshape({x.size(0), x.size(1), in});
  }
  TRIPOSE_CHECK(x.dim() == 3 && x.size(2) == in, who << ": expected input (B, T, " << joints << ", " << channels
                                                     << ") or (B, T, " << in << "), got " << x.sizes());
  return x;
}

}  // namespace

torch::Tensor GruLifterImpl::Head(const torch::Tensor& pooled) {
  torch::Tensor y = torch::relu(fc_in->forward(pooled));
  for (int64_t i = 0; i < options_.num_blocks(); ++i) {
    torch::Tensor r = torch::relu(blocks[2 * i]->as<torch::nn::Linear>()->forward(y));
    r = torch::relu(blocks[2 * i + 1]->as<torch::nn::Linear>()->forward(r));
    y = y + r;
  }
  return fc_out->forward(y).view({pooled.size(0), options_.num_joints(), 3});
}

torch::Tensor GruLifterImpl::ForwardReference(torch::Tensor x) {
  x = FlattenWindow(x, options_.num_joints(), options_.input_channels(), "GruLifter");
  torch::Tensor h = std::get<0>(gru->forward(x));  // (B, T, hidden), top layer
  torch::Tensor pooled = torch::cat({std::get<0>(h.max(1)), h.mean(1)}, 1);
  return Head(pooled);
}

// The fused GRU paths. Two pools compete for the cores in Debian's
// LibTorch: OpenMP (element-wise ops) and OpenBLAS's own pthreads (GEMMs);
// idle OpenMP workers spin after each parallel region while the BLAS threads
// start, and small-M GEMMs (M = batch) split poorly between BLAS threads.
// Here every GEMM and every gate update of a GRU step runs inside one OpenMP
// region, split by hidden units (output columns), each thread calling
// single-threaded BLAS on its own slice; the threads never write the same
// memory and the only synchronisation is the join at the end of each region.
//   per layer: GI = X W_ih^T + b_ih (+ b_hr, b_hz)     all steps at once
//   per step:  r = s(GI_r + W_hr h), z = s(GI_z + W_hz h),
//              g = W_hn h + b_hn, n = tanh(GI_n + r g), h' = n + z (h - n)
// Training (autograd on) wraps one layer in a custom autograd function whose
// backward runs the same split (backpropagation through time):
//   dn = dh (1 - z), dz = dh (h - n), a_n' = dn (1 - n^2),
//   a_r' = a_n' g r (1 - r), a_z' = dz z (1 - z),
//   dh_prev = dh z + [a_r', a_z', a_n' r] W_hh,
// then the weight gradients as one GEMM each over all steps. Both are
// checked against torch::nn::GRU in models_test.
namespace {

struct ColumnSplit {
  std::vector<int64_t> bounds;  // parts + 1 boundaries in [0, n]
  explicit ColumnSplit(int64_t n) {
    const int64_t parts = std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), n / 16));
    for (int64_t k = 0; k <= parts; ++k) bounds.push_back(n * k / parts);
  }
  int64_t parts() const { return static_cast<int64_t>(bounds.size()) - 1; }
};

// Runs fn(begin, size) -- or fn(part, begin, size) -- for every part, one
// OpenMP thread each, with autograd off and the caller's inference mode (both
// are thread-local).
template <typename Fn>
void ForEachPart(const ColumnSplit& split, const Fn& fn) {
  const bool inference = c10::InferenceMode::is_enabled();
  at::parallel_for(0, split.parts(), 1, [&](int64_t begin, int64_t end) {
    c10::InferenceMode guard_inference(inference);
    torch::NoGradGuard guard_grad;
    for (int64_t k = begin; k < end; ++k) {
      if constexpr (std::is_invocable_v<const Fn&, int64_t, int64_t, int64_t>) {
        fn(k, split.bounds[k], split.bounds[k + 1] - split.bounds[k]);
      } else {
        fn(split.bounds[k], split.bounds[k + 1] - split.bounds[k]);
      }
    }
  });
}

// x W^T + b, optionally ReLU; x (M, K), W (N, K) -> (M, N). Split by N.
torch::Tensor SplitLinear(const torch::Tensor& x, const torch::Tensor& W, const torch::Tensor& b, bool relu) {
  torch::Tensor out = torch::empty({x.size(0), W.size(0)}, x.options());
  ForEachPart(ColumnSplit(W.size(0)), [&](int64_t n0, int64_t n) {
    torch::Tensor o = out.narrow(1, n0, n);
    at::addmm_out(o, b.narrow(0, n0, n), x, W.narrow(0, n0, n).t());
    if (relu) o.relu_();
  });
  return out;
}

// A Bm for A (M, K) and Bm (K, N) (either may be a transposed view). Split by N.
torch::Tensor SplitMatmul(const torch::Tensor& A, const torch::Tensor& Bm) {
  torch::Tensor out = torch::empty({A.size(0), Bm.size(1)}, A.options());
  ForEachPart(ColumnSplit(Bm.size(1)), [&](int64_t n0, int64_t n) {
    torch::Tensor o = out.narrow(1, n0, n);
    at::mm_out(o, A, Bm.narrow(1, n0, n));
  });
  return out;
}

// Where one step writes its gates: (B, H) tensors (or slices of (T, B, H)).
struct GateBuffers {
  torch::Tensor r, z, g, n;  // g = W_hn h + b_hn
};

// The recurrent weights of one layer, packed once per forward pass for the
// step GEMMs: part k (hidden units [j0, j0 + n)) gets one contiguous (H, 3n)
// block [W_hr^T | W_hz^T | W_hn^T] of its units, so that a step is one GEMM
// per part, h_prev (B, H) x block (H, 3n), into the part's (B, 3n) scratch.
// One GEMM against a contiguous right-hand side runs faster in OpenBLAS than
// three against transposed views of W_hh (1 core, batch 64, H 1024: 66.7
// against 59.1 GFLOP/s, measured with numpy on the same OpenBLAS).
struct PackedRecurrent {
  std::vector<torch::Tensor> blocks;   // (H, 3 n_k)
  std::vector<torch::Tensor> scratch;  // (B, 3 n_k)
  PackedRecurrent(const torch::Tensor& w_hh, const ColumnSplit& split, int64_t B) {
    torch::NoGradGuard no_grad;
    const int64_t H = w_hh.size(1);
    for (int64_t k = 0; k < split.parts(); ++k) {
      const int64_t j0 = split.bounds[k], n = split.bounds[k + 1] - j0;
      blocks.push_back(
          torch::cat({w_hh.narrow(0, j0, n), w_hh.narrow(0, H + j0, n), w_hh.narrow(0, 2 * H + j0, n)}, 0)
              .t()
              .contiguous());
      scratch.push_back(torch::empty({B, 3 * n}, w_hh.options()));
    }
  }
};

// One GRU step for part k, hidden units [j0, j0 + n): gi_t (B, 3H), h_prev
// (B, H), writes the gates and h_out (B, H) for those units.
void GruStepPart(const torch::Tensor& gi_t, const torch::Tensor& h_prev, PackedRecurrent& packed,
                 const torch::Tensor& b_hh, const GateBuffers& buf, torch::Tensor& h_out, int64_t H, int64_t k,
                 int64_t j0, int64_t n) {
  torch::Tensor& gh = packed.scratch[k];
  at::mm_out(gh, h_prev, packed.blocks[k]);  // [W_hr h | W_hz h | W_hn h] for these units
  torch::Tensor r = buf.r.narrow(1, j0, n), z = buf.z.narrow(1, j0, n);
  torch::Tensor g = buf.g.narrow(1, j0, n), nn = buf.n.narrow(1, j0, n);
  at::add_out(r, gh.narrow(1, 0, n), gi_t.narrow(1, j0, n)).sigmoid_();
  at::add_out(z, gh.narrow(1, n, n), gi_t.narrow(1, H + j0, n)).sigmoid_();
  at::add_out(g, gh.narrow(1, 2 * n, n), b_hh.narrow(0, 2 * H + j0, n));
  at::mul_out(nn, g, r).add_(gi_t.narrow(1, 2 * H + j0, n)).tanh_();
  torch::Tensor ho = h_out.narrow(1, j0, n);
  at::sub_out(ho, h_prev.narrow(1, j0, n), nn).mul_(z).add_(nn);  // h' = n + z (h - n)
}

// b_ih with b_hr and b_hz folded in (they add to the input projection;
// b_hn stays inside r * (.)).
torch::Tensor InputBias(const torch::Tensor& b_ih, const torch::Tensor& b_hh, int64_t H) {
  torch::Tensor bias = b_ih.clone();
  bias.narrow(0, 0, 2 * H).add_(b_hh.narrow(0, 0, 2 * H));
  return bias;
}

using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

// One GRU layer for training: x (T, B, in) -> h (T, B, H).
struct GruLayerFunction : public torch::autograd::Function<GruLayerFunction> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, const torch::Tensor& w_ih,
                               const torch::Tensor& w_hh, const torch::Tensor& b_ih, const torch::Tensor& b_hh) {
    ScopedBlasThreads single_threaded_blas(1);
    const int64_t T = x.size(0), B = x.size(1), in = x.size(2), H = w_hh.size(1);
    auto opts = x.options();
    torch::Tensor gi = SplitLinear(x.reshape({T * B, in}), w_ih, InputBias(b_ih, b_hh, H), false).view({T, B, 3 * H});
    torch::Tensor out = torch::empty({T, B, H}, opts);
    torch::Tensor R = torch::empty({T, B, H}, opts), Z = torch::empty({T, B, H}, opts);
    torch::Tensor G = torch::empty({T, B, H}, opts), N = torch::empty({T, B, H}, opts);
    torch::Tensor h0 = torch::zeros({B, H}, opts);
    const ColumnSplit split(H);
    PackedRecurrent packed(w_hh, split, B);
    for (int64_t t = 0; t < T; ++t) {
      const torch::Tensor gi_t = gi[t];
      const torch::Tensor h_prev = t == 0 ? h0 : out[t - 1];
      torch::Tensor h_out = out[t];
      const GateBuffers buf{R[t], Z[t], G[t], N[t]};
      ForEachPart(split, [&](int64_t k, int64_t j0, int64_t n) {
        GruStepPart(gi_t, h_prev, packed, b_hh, buf, h_out, H, k, j0, n);
      });
    }
    ctx->save_for_backward({x, w_ih, w_hh, out, R, Z, G, N});
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grad_outputs) {
    ScopedBlasThreads single_threaded_blas(1);
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor &x = saved[0], &w_ih = saved[1], &w_hh = saved[2], &out = saved[3];
    const torch::Tensor &R = saved[4], &Z = saved[5], &G = saved[6], &N = saved[7];
    const int64_t T = x.size(0), B = x.size(1), in = x.size(2), H = w_hh.size(1);
    auto opts = out.options();
    torch::Tensor d_out = grad_outputs[0].defined() ? grad_outputs[0].contiguous() : torch::zeros_like(out);
    torch::Tensor dGI = torch::empty({T, B, 3 * H}, opts);  // d(pre-activations) of r, z and the n input part
    torch::Tensor dGH = torch::empty({T, B, 3 * H}, opts);  // ... of r, z and g = W_hn h + b_hn
    torch::Tensor dh = torch::empty({B, H}, opts);          // total dL/dh_t
    torch::Tensor dh_carry = torch::zeros({B, H}, opts);    // from step t + 1
    torch::Tensor dh_direct = torch::empty({B, H}, opts);   // dh z
    torch::Tensor tmp = torch::empty({B, H}, opts);
    torch::Tensor h0 = torch::zeros({B, H}, opts);
    const ColumnSplit split(H);
    for (int64_t t = T - 1; t >= 0; --t) {
      const torch::Tensor h_prev = t == 0 ? h0 : out[t - 1];
      const torch::Tensor r_t = R[t], z_t = Z[t], g_t = G[t], n_t = N[t], d_out_t = d_out[t];
      const torch::Tensor dgi = dGI[t], dgh = dGH[t];
      ForEachPart(split, [&](int64_t j0, int64_t n) {
        auto sl = [&](const torch::Tensor& a) { return a.narrow(1, j0, n); };
        torch::Tensor r = sl(r_t), z = sl(z_t), g = sl(g_t), nn = sl(n_t);
        torch::Tensor d = sl(dh), w = sl(tmp);
        at::add_out(d, sl(d_out_t), sl(dh_carry));
        torch::Tensor dd = sl(dh_direct);
        at::mul_out(dd, d, z);
        torch::Tensor da_n = dgi.narrow(1, 2 * H + j0, n);
        // a_n' = dh (1 - z) (1 - n^2)
        at::mul_out(w, nn, nn).neg_().add_(1.0);
        at::rsub_out(da_n, z, 1.0).mul_(d).mul_(w);
        // a_z' = dh (h - n) z (1 - z)
        torch::Tensor da_z = dgi.narrow(1, H + j0, n);
        at::sub_out(da_z, sl(h_prev), nn).mul_(d);
        at::rsub_out(w, z, 1.0).mul_(z);
        da_z.mul_(w);
        // a_r' = a_n' g r (1 - r)
        torch::Tensor da_r = dgi.narrow(1, j0, n);
        at::mul_out(da_r, da_n, g);
        at::rsub_out(w, r, 1.0).mul_(r);
        da_r.mul_(w);
        dgh.narrow(1, j0, n).copy_(da_r);
        dgh.narrow(1, H + j0, n).copy_(da_z);
        torch::Tensor dg = dgh.narrow(1, 2 * H + j0, n);
        at::mul_out(dg, da_n, r);
      });
      // dh_prev = dh z + dGH_t W_hh, split by the units of h_prev.
      ForEachPart(split, [&](int64_t j0, int64_t n) {
        torch::Tensor c = dh_carry.narrow(1, j0, n);
        at::addmm_out(c, dh_direct.narrow(1, j0, n), dgh, w_hh.narrow(1, j0, n));
      });
    }
    // Weight gradients over all steps at once.
    torch::Tensor h_prev_all = torch::cat({h0.unsqueeze(0), out.narrow(0, 0, T - 1)}, 0).view({T * B, H});
    torch::Tensor dGI2 = dGI.view({T * B, 3 * H}), dGH2 = dGH.view({T * B, 3 * H});
    torch::Tensor d_w_hh = SplitMatmul(h_prev_all.t(), dGH2).t().contiguous();              // (3H, H)
    torch::Tensor d_w_ih = SplitMatmul(x.reshape({T * B, in}).t(), dGI2).t().contiguous();  // (3H, in)
    torch::Tensor d_b_ih = dGI2.sum(0), d_b_hh = dGH2.sum(0);
    torch::Tensor d_x;
    if (ctx->needs_input_grad(0)) d_x = SplitMatmul(dGI2, w_ih).view({T, B, in});
    return {d_x, d_w_ih, d_w_hh, d_b_ih, d_b_hh};
  }
};

}  // namespace

torch::Tensor GruLifterImpl::PooledFused(const torch::Tensor& x_btc) {
  const int64_t B = x_btc.size(0), T = x_btc.size(1), H = options_.hidden();
  const int64_t L = options_.gru_layers();
  const std::vector<torch::Tensor> weights = gru->all_weights();  // per layer: w_ih, w_hh, b_ih, b_hh
  TRIPOSE_CHECK(static_cast<int64_t>(weights.size()) == 4 * L, "GruLifter: unexpected GRU weight layout");
  torch::Tensor layer_in = x_btc.transpose(0, 1).contiguous();  // (T, B, in)

  if (torch::GradMode::is_enabled()) {  // training: autograd through GruLayerFunction
    for (int64_t l = 0; l < L; ++l)
      layer_in =
          GruLayerFunction::apply(layer_in, weights[4 * l], weights[4 * l + 1], weights[4 * l + 2], weights[4 * l + 3]);
    return torch::cat({std::get<0>(layer_in.max(0)), layer_in.mean(0)}, 1);
  }

  // Inference: no stored gates; the top layer keeps a running max and sum.
  ScopedBlasThreads single_threaded_blas(1);
  const ColumnSplit split(H);
  torch::Tensor pool_max, pool_sum;
  auto opts = x_btc.options();
  const GateBuffers buf{torch::empty({B, H}, opts), torch::empty({B, H}, opts), torch::empty({B, H}, opts),
                        torch::empty({B, H}, opts)};
  for (int64_t l = 0; l < L; ++l) {
    const torch::Tensor &w_ih = weights[4 * l], &w_hh = weights[4 * l + 1];
    const torch::Tensor &b_ih = weights[4 * l + 2], &b_hh = weights[4 * l + 3];
    const bool top = (l == L - 1);
    const int64_t in = layer_in.size(2);
    torch::Tensor gi =
        SplitLinear(layer_in.view({T * B, in}), w_ih, InputBias(b_ih, b_hh, H), false).view({T, B, 3 * H});
    torch::Tensor out = top ? torch::Tensor() : torch::empty({T, B, H}, opts);
    PackedRecurrent packed(w_hh, split, B);
    torch::Tensor h_prev = torch::zeros({B, H}, opts);
    torch::Tensor h_next = torch::empty({B, H}, opts);
    if (top) {
      pool_max = torch::full({B, H}, -std::numeric_limits<double>::infinity(), opts);
      pool_sum = torch::zeros({B, H}, opts);
    }
    for (int64_t t = 0; t < T; ++t) {
      const torch::Tensor gi_t = gi[t];
      torch::Tensor h_out = top ? h_next : out[t];
      ForEachPart(split, [&](int64_t k, int64_t j0, int64_t n) {
        GruStepPart(gi_t, h_prev, packed, b_hh, buf, h_out, H, k, j0, n);
        if (top) {
          torch::Tensor m = pool_max.narrow(1, j0, n);
          at::maximum_out(m, m, h_out.narrow(1, j0, n));
          pool_sum.narrow(1, j0, n).add_(h_out.narrow(1, j0, n));
        }
      });
      if (top) {
        std::swap(h_prev, h_next);
      } else {
        h_prev = h_out;
      }
    }
    if (!top) layer_in = out;
  }
  return torch::cat({pool_max, pool_sum.div_(static_cast<double>(T))}, 1);
}

torch::Tensor GruLifterImpl::HeadFused(const torch::Tensor& pooled) {
  ScopedBlasThreads single_threaded_blas(1);
  torch::Tensor y = SplitLinear(pooled, fc_in->weight, fc_in->bias, true);
  for (int64_t i = 0; i < options_.num_blocks(); ++i) {
    const auto& l1 = blocks[2 * i]->as<torch::nn::Linear>();
    const auto& l2 = blocks[2 * i + 1]->as<torch::nn::Linear>();
    torch::Tensor r = SplitLinear(y, l1->weight, l1->bias, true);
    y.add_(SplitLinear(r, l2->weight, l2->bias, true));
  }
  return SplitLinear(y, fc_out->weight, fc_out->bias, false).view({pooled.size(0), options_.num_joints(), 3});
}

torch::Tensor GruLifterImpl::forward(torch::Tensor x) {
  const bool fused = x.device().is_cpu() && (x.scalar_type() == torch::kFloat || x.scalar_type() == torch::kDouble);
  if (!fused) return ForwardReference(x);
  x = FlattenWindow(x, options_.num_joints(), options_.input_channels(), "GruLifter");
  TRIPOSE_CHECK(x.size(1) >= 1, "GruLifter: expected at least one frame, got " << x.sizes());
  torch::Tensor pooled = PooledFused(x);
  return torch::GradMode::is_enabled() ? Head(pooled) : HeadFused(pooled);
}

// ---------------------------------------------------------------- TCN

TcnLifterImpl::TcnLifterImpl(const TcnLifterOptions& options) : options_(options) {
  options_.Check();
  const auto& fw = options_.filter_widths();
  const int64_t C = options_.channels();
  const int64_t in = options_.num_joints() * options_.input_channels();
  expand_conv = register_module("expand_conv", torch::nn::Conv1d(torch::nn::Conv1dOptions(in, C, fw[0]).bias(false)));
  expand_bn = register_module("expand_bn", torch::nn::BatchNorm1d(torch::nn::BatchNormOptions(C).momentum(0.1)));
  convs = register_module("convs", torch::nn::ModuleList());
  bns = register_module("bns", torch::nn::ModuleList());
  int64_t dilation = fw[0];
  receptive_field_ = fw[0];
  for (size_t k = 1; k < fw.size(); ++k) {
    pads_.push_back((fw[k] - 1) * dilation / 2);
    convs->push_back(torch::nn::Conv1d(torch::nn::Conv1dOptions(C, C, fw[k]).dilation(dilation).bias(false)));
    bns->push_back(torch::nn::BatchNorm1d(torch::nn::BatchNormOptions(C).momentum(0.1)));
    convs->push_back(torch::nn::Conv1d(torch::nn::Conv1dOptions(C, C, 1).bias(false)));
    bns->push_back(torch::nn::BatchNorm1d(torch::nn::BatchNormOptions(C).momentum(0.1)));
    dilation *= fw[k];
    receptive_field_ *= fw[k];
  }
  shrink = register_module("shrink", torch::nn::Conv1d(torch::nn::Conv1dOptions(C, options_.num_joints() * 3, 1)));
  drop = register_module("drop", torch::nn::Dropout(torch::nn::DropoutOptions(options_.dropout())));
}

torch::Tensor TcnLifterImpl::ForwardSequence(torch::Tensor x) {
  x = FlattenWindow(x, options_.num_joints(), options_.input_channels(), "TcnLifter");
  const int64_t B = x.size(0), T = x.size(1);
  TRIPOSE_CHECK(T >= receptive_field_, "TcnLifter: expected at least " << receptive_field_ << " frames, got " << T);
  x = x.permute({0, 2, 1});  // (B, C_in, T)
  x = drop->forward(torch::relu(expand_bn->forward(expand_conv->forward(x))));
  for (size_t k = 0; k < pads_.size(); ++k) {
    const int64_t pad = pads_[k];
    torch::Tensor res = x.narrow(2, pad, x.size(2) - 2 * pad);
    x = drop->forward(torch::relu(
        bns[2 * k]->as<torch::nn::BatchNorm1d>()->forward(convs[2 * k]->as<torch::nn::Conv1d>()->forward(x))));
    x = res + drop->forward(torch::relu(bns[2 * k + 1]->as<torch::nn::BatchNorm1d>()->forward(
                  convs[2 * k + 1]->as<torch::nn::Conv1d>()->forward(x))));
  }
  x = shrink->forward(x);  // (B, J*3, T_out)
  const int64_t t_out = T - receptive_field_ + 1;
  return x.permute({0, 2, 1}).reshape({B, t_out, options_.num_joints(), 3});
}

torch::Tensor TcnLifterImpl::forward(torch::Tensor x) {
  TRIPOSE_CHECK(x.dim() >= 2 && x.size(1) == receptive_field_,
                "TcnLifter: expected a window of " << receptive_field_ << " frames, got " << x.sizes());
  return ForwardSequence(x).select(1, 0);
}

// ---------------------------------------------------------------- factory

std::string LifterKindName(LifterKind kind) {
  switch (kind) {
    case LifterKind::kGru:
      return "gru";
    case LifterKind::kSingle:
      return "single";
    case LifterKind::kTcn:
      return "tcn";
  }
  return "gru";
}

LifterKind ParseLifterKind(const std::string& name, const std::string& where) {
  for (LifterKind k : {LifterKind::kGru, LifterKind::kSingle, LifterKind::kTcn})
    if (LifterKindName(k) == name) return k;
  TRIPOSE_FAIL(where << ": the lifter must be gru, tcn or single, got '" << name << "'");
}

GruLifterOptions ResolveGruOptions(const LifterSpec& spec) {
  TRIPOSE_CHECK(spec.hidden >= 1, "LifterSpec.hidden: expected >= 1, got " << spec.hidden);
  const int64_t window = spec.kind == LifterKind::kSingle ? 1 : spec.window;
  TRIPOSE_CHECK(window >= 1, "LifterSpec.window: expected >= 1, got " << spec.window);
  GruLifterOptions o;
  TRIPOSE_CHECK(spec.fc_width >= 0, "LifterSpec.fc_width: expected >= 0 (0: by the GRU width), got " << spec.fc_width);
  const int64_t fc = spec.fc_width > 0 ? spec.fc_width : (spec.hidden == 1024 ? 1000 : spec.hidden);
  o.hidden(spec.hidden).fc_width(fc).num_blocks(spec.num_blocks).window(window).input_channels(spec.input_channels());
  o.Check();
  return o;
}

TcnLifterOptions ResolveTcnOptions(const LifterSpec& spec) {
  TRIPOSE_CHECK(spec.hidden >= 1, "LifterSpec.hidden: expected >= 1, got " << spec.hidden);
  std::vector<int64_t> widths;
  int64_t w = spec.window;
  while (w > 1 && w % 3 == 0) {
    widths.push_back(3);
    w /= 3;
  }
  TRIPOSE_CHECK(w == 1 && !widths.empty(),
                "LifterSpec.window: the TCN needs a power of 3 (3, 9, 27, 81, ...), got " << spec.window);
  TcnLifterOptions o;
  o.filter_widths(widths).channels(spec.hidden).dropout(spec.dropout).input_channels(spec.input_channels());
  o.Check();
  return o;
}

std::string LifterInputNormName(LifterInputNorm n) {
  switch (n) {
    case LifterInputNorm::kWidth:
      return "width";
    case LifterInputNorm::kRoot:
      return "root";
    case LifterInputNorm::kFrame:
      return "frame";
  }
  return "?";
}

LifterInputNorm ParseLifterInputNorm(const std::string& name, const std::string& where) {
  if (name == "width") return LifterInputNorm::kWidth;
  if (name == "root") return LifterInputNorm::kRoot;
  if (name == "frame") return LifterInputNorm::kFrame;
  TRIPOSE_FAIL(where << ": unknown input normalisation '" << name << "' (expected root, frame or width)");
}

torch::Tensor LifterInput(const torch::Tensor& xy, const torch::Tensor& conf, const LifterSpec& spec) {
  TRIPOSE_CHECK(xy.defined() && xy.dim() == 4 && xy.size(3) == 2,
                "LifterInput: expected xy (B,T,J,2), got " << (xy.defined() ? xy.sizes() : at::IntArrayRef{}));
  TRIPOSE_CHECK(conf.defined() && conf.dim() == 3 && conf.size(0) == xy.size(0) && conf.size(1) == xy.size(1) &&
                    conf.size(2) == xy.size(2),
                "LifterInput: expected conf (B,T,J) matching xy " << xy.sizes() << ", got "
                                                                 << (conf.defined() ? conf.sizes() : at::IntArrayRef{}));
  torch::Tensor x = xy;
  const torch::Tensor present = (conf > 0).to(xy.dtype());  // (B,T,J)
  if (spec.input != LifterInputNorm::kWidth) {
    const torch::Tensor m = present.unsqueeze(-1);            // (B,T,J,1)
    const torch::Tensor n = m.sum(2, true);                   // (B,T,1,1)
    const torch::Tensor mean = (x * m).sum(2, true) / n.clamp_min(1);
    const torch::Tensor root_ok = m.narrow(2, 0, 1);          // (B,T,1,1)
    const torch::Tensor root = root_ok * x.narrow(2, 0, 1) + (1 - root_ok) * mean;
    x = (x - root) * m;
    // One scale per window (root) or per frame (frame).
    const std::vector<int64_t> dims =
        spec.input == LifterInputNorm::kRoot ? std::vector<int64_t>{1, 2, 3} : std::vector<int64_t>{2, 3};
    const torch::Tensor ss = (x * x).sum(dims, true);
    const torch::Tensor count = m.sum(dims, true);
    const torch::Tensor scale = (ss / count.clamp_min(1)).sqrt().clamp_min(1e-6);
    x = x / scale;
  }
  if (spec.confidence) x = torch::cat({x, (conf.clamp(0, 1) * present).unsqueeze(-1).to(x.dtype())}, 3);
  return x;
}

std::shared_ptr<LifterImpl> MakeLifter(const LifterSpec& spec) {
  if (spec.kind == LifterKind::kTcn) return std::make_shared<TcnLifterImpl>(ResolveTcnOptions(spec));
  return std::make_shared<GruLifterImpl>(ResolveGruOptions(spec));
}

}  // namespace tripose
