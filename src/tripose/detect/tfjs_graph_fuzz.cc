// libFuzzer: the TensorFlow.js graph-model loader (GraphModel::Parse) on
// arbitrary bytes: the model.json text, then a NUL byte, then the bytes of
// every weights shard it names. A model that parses is run once on zeros of
// its declared input shape (unknown sizes as 1) when that is small; any
// failure must be a tripose::Error that says what is wrong.
#include <cstring>

#include <torch/torch.h>

#include "tripose/core/fuzz_testing.h"
#include "tripose/detect/tfjs_graph.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tripose;
  const std::string all = fuzz::AsString(data, size);
  const size_t nul = all.find('\0');
  const std::string text = all.substr(0, nul);
  const std::string shard = nul == std::string::npos ? std::string() : all.substr(nul + 1);
  tfjs::GraphModelLimits limits;
  limits.max_weight_bytes = 1 << 20;
  limits.max_nodes = 1000;
  limits.max_tensor_elements = 1 << 18;
  fuzz::OnlyTriposeErrors([&] {
    const tfjs::GraphModel m =
        tfjs::GraphModel::Parse(text, [&](const std::string&) { return shard; }, "fuzz.json", torch::kCPU, limits);
    std::vector<torch::Tensor> inputs;
    for (size_t k = 0; k < m.InputNames().size(); ++k) {
      std::vector<int64_t> shape;
      int64_t n = 1;
      for (int64_t d : m.InputShapes()[k]) {
        shape.push_back(d < 0 ? 1 : d);
        n *= std::max<int64_t>(1, d);
        if (n > 4096) return;
      }
      inputs.push_back(torch::zeros(shape, m.InputTypes()[k]));
    }
    (void)m.Run(inputs);
  });
  return 0;
}
