#include "tripose/pipeline/detect.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>
#include <thread>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <torch/torch.h>

#include "tripose/core/error.h"
#include "tripose/core/fs.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/progress.h"
#include "tripose/io/capture.h"

namespace tripose {
namespace {

constexpr int kMaxFailuresInRow = 30;
constexpr double kPersonConfidence = kMoveNetMinConfidence;  // summary: a frame "has a person"

std::string Stem(const std::string& path) {
  std::string b = BaseName(path);
  const size_t dot = b.rfind('.');
  return dot == std::string::npos || dot == 0 ? b : b.substr(0, dot);
}

// The trial a video belongs to: its folder, or the one above a "videos" folder.
std::string SequenceFromVideo(const std::string& video) {
  std::string dir = DirName(video);
  std::string name = BaseName(dir);
  std::string lower;
  for (char c : name) lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  if (lower.rfind("video", 0) == 0 || lower == "vid" || lower == "vids") name = BaseName(DirName(dir));
  if (name.empty() || name == "." || name == "/") name = "sequence";
  return name;
}

struct Chunk {
  int64_t first = 0, last = 0;  // frames planned
};

std::string ChunkName(int64_t first, int64_t last) {
  std::ostringstream os;
  os << std::setw(8) << std::setfill('0') << first << "-" << std::setw(8) << std::setfill('0') << last << ".json";
  return os.str();
}

// The frame a camera's range ends at (inclusive); huge when the video does
// not say its length.
int64_t LastWanted(const DetectOptions& o, int64_t count) {
  if (o.last_frame >= 0) return o.last_frame;
  return count > 0 ? count - 1 : std::numeric_limits<int64_t>::max() / 4;
}

// Chunk k of the range: frames [max(first, c0), min(last, c0 + n - 1)] with
// c0 = (first / n + k) * n; the chunks are aligned to multiples of n so that
// runs over different ranges share them.
Chunk PlannedChunk(const DetectOptions& o, int64_t last_wanted, int64_t k) {
  const int64_t n = o.chunk_frames;
  const int64_t c0 = (o.first_frame / n + k) * n;
  return {std::max(o.first_frame, c0), std::min(last_wanted, c0 + n - 1)};
}

// What the detections depend on. The model is named by its kind, its
// weights' size and node count, not its path (a moved or installed tree
// keeps its detections).
Json Settings(const MoveNetOptions& m, const MoveNet& net, int chunk_frames) {
  return {{"model", MoveNetKindName(m.kind)},
          {"model_weight_bytes", net.Graph().WeightBytes()},
          {"model_nodes", net.Graph().NodeCount()},
          {"crop_min_score", m.crop_min_score},
          {"multipose_size", m.multipose_size},
          {"min_person_score", m.min_person_score},
          {"chunk_frames", chunk_frames}};
}

Json PersonJson(int64_t frame, const PersonDetection& d) {
  Json kp = Json::array();
  for (float v : d.kp) kp.push_back(std::round(double(v) * 1000.0) / 1000.0);
  return {{"image_id", frame}, {"category_id", 1}, {"keypoints", kp}, {"score", std::round(d.score * 1e4) / 1e4}};
}

struct CameraJob {
  std::string name, video, dir;
  int width = 0, height = 0;
  double fps = 0;
  int64_t count = 0;
  std::atomic<int64_t> done{0};  // frames of the range passed (detected, reused or failed)
  DetectCameraSummary summary;
  std::string error;
};

void RunCamera(const DetectOptions& o, const MoveNet& net, CameraJob* job) {
  const auto t0 = std::chrono::steady_clock::now();
  cv::VideoCapture cap(job->video, cv::CAP_FFMPEG);
  TRIPOSE_CHECK(cap.isOpened(), job->video << ": OpenCV (FFmpeg) cannot open this video");
  const int64_t last_wanted = LastWanted(o, job->count);
  // Chunk files already written by an earlier run with these settings.
  auto existing = [&](const Chunk& c) -> bool {
    const std::string p = JoinPath(job->dir, ChunkName(c.first, c.last));
    if (!PathExists(p)) return false;
    const Json j = ReadJsonFile(p);
    return j.is_object() && j.value("complete", false);
  };
  cv::Mat frame;
  int failures_in_row = 0;
  bool ended = false;
  int64_t i = 0;
  for (int64_t k = 0; !ended; ++k) {
    const Chunk c = PlannedChunk(o, last_wanted, k);
    if (c.first > last_wanted) break;
    const bool reuse = existing(c);
    Json results = Json::array();
    int64_t failed = 0;
    MoveNetCrop crop;  // each chunk starts from the whole frame
    for (; i <= c.last; ++i) {
      const bool in_range = i >= c.first;
      const bool ok = (in_range && !reuse) ? cap.read(frame) : cap.grab();
      if (!ok) {
        if (job->count > 0 && i >= job->count) {
          ended = true;
          break;
        }
        ++failures_in_row;
        if (in_range) {
          ++failed;
          job->done.fetch_add(1);
        }
        if (job->count <= 0 || failures_in_row > kMaxFailuresInRow) {
          ended = true;
          ++i;
          break;
        }
        continue;
      }
      failures_in_row = 0;
      if (!in_range) continue;
      if (!reuse) {
        TRIPOSE_CHECK(frame.cols == job->width && frame.rows == job->height,
                      job->video << ": frame " << i << " is " << frame.cols << "x" << frame.rows << ", the video "
                                 << job->width << "x" << job->height);
        if (frame.type() != CV_8UC3) {
          cv::Mat tmp;
          if (frame.channels() == 1) cv::cvtColor(frame, tmp, cv::COLOR_GRAY2BGR);
          else if (frame.channels() == 4) cv::cvtColor(frame, tmp, cv::COLOR_BGRA2BGR);
          else TRIPOSE_FAIL(job->video << ": frame " << i << " has " << frame.channels() << " channels");
          frame = tmp;
        }
        for (const PersonDetection& d : net.Detect(frame, &crop)) results.push_back(PersonJson(i, d));
        ++job->summary.frames_detected;
      } else {
        ++job->summary.frames_reused;
      }
      job->done.fetch_add(1);
    }
    if (reuse) continue;
    const int64_t last_done = std::min(c.last, i - 1);
    if (last_done < c.first && !ended) continue;
    // A chunk the video ended in is written under its planned name with
    // what it has: a rerun reuses it and stops there too.
    const Json chunk = {{"video", job->video}, {"frames", {c.first, c.last}},  {"frames_read_to", last_done},
                        {"video_ended", ended}, {"failed_frames", failed}, {"complete", true},
                        {"results", results}};
    WriteFileAtomic(JoinPath(job->dir, ChunkName(c.first, c.last)), chunk.dump());
    job->summary.frames_failed += failed;
  }
  job->summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void DetectOptions::Check() const {
  TRIPOSE_CHECK(!videos.empty(), "detect: give one video per camera");
  TRIPOSE_CHECK(!out.empty() || !import, "detect: --out is required (or --no-import with --detections)");
  TRIPOSE_CHECK(!out.empty() || !detections.empty(), "detect: give --out or --detections");
  TRIPOSE_CHECK(camera_names.empty() || camera_names.size() == videos.size(),
                "detect: " << camera_names.size() << " camera names for " << videos.size() << " videos");
  TRIPOSE_CHECK(threads >= 0 && threads <= 256, "detect: --threads must be in [0, 256]");
  TRIPOSE_CHECK(first_frame >= 0, "detect: the first frame must be >= 0");
  TRIPOSE_CHECK(last_frame < 0 || last_frame >= first_frame, "detect: the last frame is before the first");
  TRIPOSE_CHECK(chunk_frames >= 1 && chunk_frames <= 1000000, "detect: --chunk-frames must be in [1, 1000000]");
  model.Check();
}

DetectSummary RunDetectImpl(const DetectOptions& o) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  DetectSummary s;
  std::vector<std::string> names = o.camera_names;
  if (names.empty())
    for (const std::string& v : o.videos) names.push_back(Stem(v));
  for (size_t a = 0; a < names.size(); ++a) {
    TRIPOSE_CHECK(!names[a].empty() && names[a].find('/') == std::string::npos && names[a] != "." && names[a] != "..",
                  "detect: camera name \"" << names[a] << "\" is not a file name");
    for (size_t b = 0; b < a; ++b)
      TRIPOSE_CHECK(names[a] != names[b], "detect: two cameras are named " << names[a]
                                                                          << " (give --cameras with distinct names)");
  }
  std::vector<std::unique_ptr<CameraJob>> jobs;
  for (size_t c = 0; c < o.videos.size(); ++c) {
    TRIPOSE_CHECK(PathExists(o.videos[c]), "detect: " << o.videos[c] << ": no such video");
    cv::VideoCapture cap(o.videos[c], cv::CAP_FFMPEG);
    TRIPOSE_CHECK(cap.isOpened(), "detect: " << o.videos[c] << ": OpenCV (FFmpeg) cannot open this video");
    auto job = std::make_unique<CameraJob>();
    job->name = names[c];
    job->video = o.videos[c];
    job->width = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
    job->height = static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
    job->fps = cap.get(cv::CAP_PROP_FPS);
    job->count = std::max<int64_t>(0, static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_COUNT)));
    TRIPOSE_CHECK(job->width > 0 && job->height > 0, "detect: " << o.videos[c] << ": no frame size (not a video?)");
    jobs.push_back(std::move(job));
  }
  const MoveNet net(o.model);
  s.model = MoveNetKindName(o.model.kind);
  s.model_path = net.ModelPath();
  s.detections_dir = o.detections.empty() ? o.out + ".detections" : o.detections;
  MakeDirs(s.detections_dir);
  FolderLock lock(s.detections_dir, "detect");
  const Json settings = Settings(o.model, net, o.chunk_frames);
  const std::string settings_path = JoinPath(s.detections_dir, "settings.json");
  if (PathExists(settings_path)) {
    const Json old = ReadJsonFile(settings_path);
    TRIPOSE_CHECK(old == settings, "detect: " << s.detections_dir << " holds detections made with other settings ("
                                              << old.dump() << "); give another --detections folder or remove it");
  } else {
    WriteFileAtomic(settings_path, settings.dump(2));
  }
  for (auto& j : jobs) {
    j->dir = JoinPath(s.detections_dir, j->name);
    MakeDirs(j->dir);
  }

  // Cameras in parallel; LibTorch gets the cores the workers leave.
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const int threads = o.threads > 0 ? o.threads : cores;
  const int workers = std::max(1, std::min<int>(threads, static_cast<int>(jobs.size())));
  const int torch_threads = std::max(1, threads / workers);
  torch::set_num_threads(torch_threads);
  int64_t total = 0;
  for (const auto& j : jobs) {
    const int64_t last = o.last_frame >= 0 ? o.last_frame : (j->count > 0 ? j->count - 1 : o.first_frame);
    total += std::max<int64_t>(0, last - o.first_frame + 1);
  }
  std::atomic<size_t> next{0};
  std::atomic<int> finished{0};
  std::vector<std::thread> pool;
  for (int w = 0; w < workers; ++w) {
    pool.emplace_back([&] {
      // LibTorch's OpenMP thread count is per calling thread: set it in each
      // worker, or every worker starts all cores' threads (measured: 4 cameras
      // of Lightning on 2 cores ran at 25 frames/s so, not 50+).
      torch::set_num_threads(torch_threads);
      for (size_t k = next.fetch_add(1); k < jobs.size(); k = next.fetch_add(1)) {
        try {
          RunCamera(o, net, jobs[k].get());
        } catch (const std::exception& e) {
          jobs[k]->error = e.what();
        }
      }
      finished.fetch_add(1);
    });
  }
  {
    ProgressOptions po;
    if (!o.progress) po.style = ProgressOptions::Style::kSilent;
    ProgressBar bar("detect " + std::string(MoveNetKindName(o.model.kind)), std::max<int64_t>(1, total), po);
    auto sum = [&] {
      int64_t d = 0;
      for (const auto& j : jobs) d += j->done.load();
      return d;
    };
    bool running = true;
    while (running) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      running = finished.load() < workers;
      bar.Update(sum());
    }
    for (auto& t : pool) t.join();
    bar.Finish();
  }
  for (const auto& j : jobs) TRIPOSE_CHECK(j->error.empty(), "detect: camera " << j->name << ": " << j->error);

  // Merge each camera's chunks into one COCO results file.
  std::vector<std::string> merged;
  double fps = 0;
  for (auto& j : jobs) {
    DetectCameraSummary& cs = j->summary;
    cs.name = j->name;
    cs.video = j->video;
    cs.width = j->width;
    cs.height = j->height;
    cs.fps = j->fps;
    cs.frames_in_video = j->count;
    Json all = Json::array();
    std::map<int64_t, double> best;  // frame -> best person's mean confidence
    int64_t failed_total = 0;
    const int64_t last_wanted = LastWanted(o, j->count);
    // Exactly this run's chunks: earlier runs over other ranges may have
    // left overlapping ones.
    for (int64_t k = 0;; ++k) {
      const Chunk c = PlannedChunk(o, last_wanted, k);
      if (c.first > last_wanted) break;
      const std::string p = JoinPath(j->dir, ChunkName(c.first, c.last));
      // Every planned chunk up to the video's end was written above.
      TRIPOSE_CHECK(PathExists(p), "detect: camera " << j->name << ": chunk " << p << " is missing (run detect again)");
      const Json chunk = ReadJsonFile(p);
      TRIPOSE_CHECK(chunk.is_object() && chunk.value("complete", false) && chunk.contains("results") &&
                        chunk["results"].is_array(),
                    "detect: " << p << " is not a complete detections chunk (remove it to detect its frames again)");
      failed_total += chunk.value("failed_frames", int64_t(0));
      for (const Json& r : chunk["results"]) {
        const int64_t fr = r["image_id"].get<int64_t>();
        double m = 0;
        const auto& kp = r["keypoints"];
        for (size_t q = 2; q < kp.size(); q += 3) m += kp[q].get<double>();
        m /= std::max<size_t>(1, kp.size() / 3);
        best[fr] = std::max(best.count(fr) ? best[fr] : 0.0, m);
        all.push_back(r);
      }
      if (chunk.value("video_ended", false)) break;
    }
    cs.frames_failed = failed_total;
    double conf = 0;
    for (const auto& [fr, m] : best) {
      if (m >= kPersonConfidence) {
        ++cs.frames_with_person;
        conf += m;
      }
    }
    cs.mean_confidence = cs.frames_with_person ? conf / cs.frames_with_person : 0.0;
    TRIPOSE_CHECK(!all.empty(), "detect: camera " << j->name << " (" << j->video << "): no frame was detected in the range");
    const std::string path = JoinPath(s.detections_dir, j->name + ".json");
    WriteFileAtomic(path, all.dump());
    merged.push_back(path);
    if (cs.frames_failed > 0)
      s.warnings.push_back("camera " + j->name + ": " + std::to_string(cs.frames_failed) +
                           " frames failed to decode and have no detection");
    if (cs.frames_with_person * 2 < static_cast<int64_t>(best.size()))
      s.warnings.push_back("camera " + j->name + ": a person (mean confidence >= " + std::to_string(kPersonConfidence).substr(0, 4) +
                           ") in only " +
                           std::to_string(cs.frames_with_person) + " of " + std::to_string(best.size()) + " frames");
    if (fps == 0) fps = j->fps;
    if (j->fps > 0 && std::abs(j->fps - fps) > 0.01) {
      std::ostringstream w;
      w << "camera " << j->name << ": runs at " << j->fps << " fps, camera " << jobs[0]->name << " at " << fps
        << ": rows are matched by frame index, so these views drift apart in time (resample the videos to one "
           "frame rate first)";
      s.warnings.push_back(w.str());
    }
    s.cameras.push_back(cs);
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  int64_t detected = 0;
  for (const auto& c : s.cameras) detected += c.frames_detected;
  s.frames_per_second = s.seconds > 0 ? detected / s.seconds : 0;

  if (o.import) {
    ImportOptions io = o.import_options;
    io.detector = "coco";
    io.inputs = merged;
    io.out = o.out;
    io.format = "coco17";
    if (io.fps <= 0 && fps > 0) io.fps = fps;
    if (io.sequence.empty()) io.sequence = SequenceFromVideo(o.videos[0]);
    if (io.camera_names.empty()) io.camera_names = names;
    if (io.calib.empty() && io.image_width == 0) {
      for (const auto& j : jobs)
        TRIPOSE_CHECK(j->width == jobs[0]->width && j->height == jobs[0]->height,
                      "detect: the videos differ in size (" << jobs[0]->name << " " << jobs[0]->width << "x"
                                                            << jobs[0]->height << ", " << j->name << " " << j->width
                                                            << "x" << j->height
                                                            << "); give --calib with each camera's intrinsics");
      io.image_width = jobs[0]->width;
      io.image_height = jobs[0]->height;
    }
    s.import_summary = RunImportImpl(io);
    s.imported = true;
    for (const std::string& w : s.import_summary.warnings) s.warnings.push_back("import: " + w);
    // Intrinsics from a calibration made at another resolution are wrong for
    // these videos, while every later step still runs: say so.
    const Capture cap = ReadCapture(o.out);
    for (size_t c = 0; c < jobs.size() && c < cap.cameras.size(); ++c) {
      const Camera& k = cap.cameras[c];
      const CameraJob& j = *jobs[c];
      if (std::abs(k.width - j.width) > 0.02 * j.width || std::abs(k.height - j.height) > 0.02 * j.height)
        s.warnings.push_back("camera " + j.name + ": the video is " + std::to_string(j.width) + "x" +
                             std::to_string(j.height) + " but its intrinsics (" + io.calib + ") are for " +
                             std::to_string(k.width) + "x" + std::to_string(k.height) +
                             ": the focal length and principal point do not fit these frames; give the calibration "
                             "of this resolution");
    }
  }
  const Json j = s.ToJson();
  WriteFileAtomic(JoinPath(s.detections_dir, "detect.json"), j.dump(2));
  if (s.imported) WriteFileAtomic(JoinPath(o.out, "detect.json"), j.dump(2));
  return s;
}

std::string DetectSummary::BriefReport() const {
  std::ostringstream os;
  os << std::fixed << std::setprecision(1);
  os << "detect (MoveNet " << model << ", " << model_path << ")\n";
  for (const auto& c : cameras) {
    os << "  " << c.name << ": " << c.width << "x" << c.height << " @ " << c.fps << " fps, " << c.frames_detected
       << " frames detected";
    if (c.frames_reused) os << ", " << c.frames_reused << " reused";
    if (c.frames_failed) os << ", " << c.frames_failed << " failed to decode";
    os << "; a person in " << c.frames_with_person << " (mean confidence " << std::setprecision(2) << c.mean_confidence
       << std::setprecision(1) << ")\n";
  }
  os << "  " << seconds << " s, " << frames_per_second << " frames/s (all cameras, decode included)\n";
  os << "  detections: " << detections_dir << "\n";
  for (const auto& w : warnings) os << "  warning: " << w << "\n";
  if (imported) os << import_summary.BriefReport();
  return os.str();
}

Json DetectSummary::ToJson() const {
  Json cams = Json::array();
  for (const auto& c : cameras)
    cams.push_back({{"name", c.name},
                    {"video", c.video},
                    {"width", c.width},
                    {"height", c.height},
                    {"fps", c.fps},
                    {"frames_in_video", c.frames_in_video},
                    {"frames_detected", c.frames_detected},
                    {"frames_reused", c.frames_reused},
                    {"frames_failed", c.frames_failed},
                    {"frames_with_person", c.frames_with_person},
                    {"mean_confidence", c.mean_confidence},
                    {"seconds", c.seconds}});
  Json j = {{"model", model},           {"model_path", model_path},         {"detections", detections_dir},
            {"cameras", cams},          {"seconds", seconds},               {"frames_per_second", frames_per_second},
            {"imported", imported},     {"warnings", warnings}};
  if (imported) j["capture"] = import_summary.capture_dir;
  return j;
}

}  // namespace tripose
