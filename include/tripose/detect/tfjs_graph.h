// TensorFlow.js graph models run on LibTorch tensors (CPU, or CUDA in a CUDA
// build of LibTorch), so that a model published for the browser runs here
// with no TensorFlow.
//
// A graph model is a folder:
//   model.json   {"format": "graph-model", "modelTopology": {"node": [...]},
//                 "weightsManifest": [{"paths": ["x.bin"], "weights": [...]}],
//                 "signature": {"inputs": {...}, "outputs": {...}}}
//   *.bin        the weight shards: each group's paths, concatenated, hold
//                its weights in manifest order (float32 / int32 / bool, or
//                quantised: float16, or uint8 / uint16 as q * scale + min).
// Every "Const" node is a weight of the same name. Tensors keep TensorFlow's
// layouts (NHWC images, HWIO and HWCM filters); the convolutions run on
// channels-last views, so no layout copy is made between them.
//
// Errors (all tripose::Error, naming the file and the node): an op outside
// SupportedOps(), a missing or short shard, a manifest whose sizes do not
// add up, a weight the graph needs but the manifest lacks, a node input
// that names no node, a cycle, inputs of the wrong dtype or shape. An op
// that fails on its inputs names its node and op.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <torch/types.h>

#include "tripose/core/json.h"

namespace tripose::tfjs {

// Returns the bytes of a weights shard, by its path as the manifest writes it.
using ShardReader = std::function<std::string(const std::string& path)>;

struct GraphModelLimits {
  int64_t max_weight_bytes = int64_t(1) << 31;  // all shards together
  int64_t max_nodes = 200000;
  int64_t max_tensor_elements = int64_t(1) << 28;  // one weight
};

class GraphModel {
 public:
  // Reads `model_json` and its shards (beside it); weights go to `device`.
  static GraphModel Load(const std::string& model_json, const torch::Device& device = torch::kCPU,
                         const GraphModelLimits& limits = {});
  // The same from the JSON text; `where` names it in errors.
  static GraphModel Parse(const std::string& json_text, const ShardReader& read_shard, const std::string& where,
                          const torch::Device& device = torch::kCPU, const GraphModelLimits& limits = {});

  // One tensor per input, in InputNames() order; returns the outputs in
  // OutputNames() order. Thread-safe (the model is immutable).
  std::vector<torch::Tensor> Run(const std::vector<torch::Tensor>& inputs) const;

  const std::vector<std::string>& InputNames() const;
  // The signature's input shapes (-1: any size) and dtypes.
  const std::vector<std::vector<int64_t>>& InputShapes() const;
  const std::vector<torch::ScalarType>& InputTypes() const;
  const std::vector<std::string>& OutputNames() const;
  // The distinct ops the graph runs (Const and Placeholder included).
  std::vector<std::string> Ops() const;
  int64_t WeightBytes() const;  // bytes of the shards
  int64_t NodeCount() const;
  const torch::Device& Device() const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

// The ops the loader executes, sorted.
const std::vector<std::string>& SupportedOps();
bool IsSupportedOp(const std::string& op);

// One op alone, with its attributes as model.json writes them ("attr": {...},
// strings base64): what GraphModel runs for a node (the unit tests use it).
std::vector<torch::Tensor> RunOp(const std::string& op, const Json& attr, const std::vector<torch::Tensor>& inputs);

// TensorFlow's "DT_FLOAT" etc. -> a LibTorch dtype; throws Error for others.
torch::ScalarType DtypeFromTf(const std::string& dt, const std::string& where);

}  // namespace tripose::tfjs
