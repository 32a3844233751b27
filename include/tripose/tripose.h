// TriPose: every public header. Link tripose::pipeline (which brings the
// lower layers) or only the layers you use (tripose::calib for
// self-calibration and triangulation). The learning layer (LibTorch) is part
// of a build made with it: TRIPOSE_HAVE_TORCH is defined then.
//
//   find_package(tripose REQUIRED)
//   target_link_libraries(app PRIVATE tripose::calib)
//
// docs/api.md shows the main calls.
#pragma once

#include "tripose/core/distributed_env.h"
#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/json.h"
#include "tripose/core/npy.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/progress.h"
#include "tripose/core/safe_path.h"
#include "tripose/core/skeleton.h"
#include "tripose/core/split.h"
#include "tripose/core/statistics.h"
#include "tripose/core/stop_signal.h"
#include "tripose/core/utf8.h"

#include "tripose/geometry/camera.h"
#include "tripose/geometry/epipolar.h"
#include "tripose/geometry/epipolar_estimator.h"
#include "tripose/geometry/metrics.h"
#include "tripose/geometry/polynomial.h"
#include "tripose/geometry/ransac.h"
#include "tripose/geometry/ransac_impl.h"
#include "tripose/geometry/rotation.h"
#include "tripose/geometry/triangulation.h"

#include "tripose/calib/bundle_adjustment.h"
#include "tripose/calib/fast_triangulation.h"
#include "tripose/calib/observations.h"
#include "tripose/calib/pair_pose.h"
#include "tripose/calib/paper_method.h"
#include "tripose/calib/rig_init.h"
#include "tripose/calib/rig_triangulation.h"
#include "tripose/calib/scale.h"
#include "tripose/calib/self_calibration.h"
#include "tripose/calib/synthetic_scene.h"
#include "tripose/calib/view_filter.h"

#include "tripose/io/alphapose.h"
#include "tripose/io/asf_amc.h"
#include "tripose/io/bvh.h"
#include "tripose/io/calibration_toml.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/io/coco.h"
#include "tripose/io/config_toml.h"
#include "tripose/io/detections.h"
#include "tripose/io/export.h"
#include "tripose/io/keypoint_formats.h"
#include "tripose/io/motion.h"
#include "tripose/io/openpose.h"

#include "tripose/synth/procedural_motion.h"
#include "tripose/synth/rig.h"
#include "tripose/synth/synthesize.h"

#ifdef TRIPOSE_HAVE_TORCH
#include "tripose/learn/camnet.h"
#include "tripose/learn/checkpoint.h"
#include "tripose/learn/critic.h"
#include "tripose/learn/dataset.h"
#include "tripose/learn/distributed.h"
#include "tripose/learn/losses.h"
#include "tripose/learn/models.h"
#include "tripose/learn/train_options.h"
#include "tripose/learn/trainer.h"
#endif  // TRIPOSE_HAVE_TORCH

#include "tripose/pipeline/bench.h"
#include "tripose/pipeline/calibrate.h"
#include "tripose/pipeline/demo.h"
#include "tripose/pipeline/eval.h"
#include "tripose/pipeline/export.h"
#include "tripose/pipeline/import.h"
#include "tripose/pipeline/infer.h"
#include "tripose/pipeline/render.h"
#include "tripose/pipeline/synth.h"
#include "tripose/pipeline/train.h"
#include "tripose/pipeline/triangulate.h"
#include "tripose/pipeline/viewer.h"
