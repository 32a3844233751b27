#include "tripose/pipeline/render.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "tripose/core/error.h"
#include "tripose/core/statistics.h"
#include "tripose/core/output_folder.h"
#include "tripose/core/fs.h"
#include "tripose/core/json.h"
#include "tripose/core/progress.h"
#include "tripose/core/joint_array.h"
#include "tripose/core/skeleton.h"
#include "tripose/io/cameras_file.h"
#include "tripose/io/capture.h"
#include "tripose/io/export.h"
#include "tripose/pipeline/viewer.h"

namespace tripose {

namespace {

cv::Scalar Bgr(const std::array<uint8_t, 3>& c) { return cv::Scalar(c[0], c[1], c[2]); }

cv::Scalar BoneColour(int child) {
  switch (SideOfJoint(child)) {
    case BodySide::kLeft:
      return Bgr(kRenderLeftBgr);
    case BodySide::kRight:
      return Bgr(kRenderRightBgr);
    case BodySide::kCentre:
      break;
  }
  return Bgr(kRenderCenterBgr);
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string Extension(const std::string& path) { return Lower(std::filesystem::path(path).extension().string()); }

int Even(double v) { return std::max(2, 2 * static_cast<int>(std::lround(v / 2))); }

bool FiniteJoint(const JointArray& a, int64_t f, int j) {
  const float* p = a.at(f, j);
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

// ---------------------------------------------------------------- 3D panel

// A fixed perspective view of a Z-up scene, framed on everything it shows.
class View3d {
 public:
  View3d(const std::vector<Eigen::Vector3d>& points, int width, int height, double azimuth_deg, double elevation_deg,
         double floor_z)
      : width_(width), height_(height), floor_z_(floor_z) {
    Eigen::Vector3d lo(1e9, 1e9, 1e9), hi(-1e9, -1e9, -1e9);
    for (const auto& p : points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    if (points.empty()) lo = hi = Eigen::Vector3d(0, 0, 1);
    lo.z() = std::min(lo.z(), floor_z);
    lo_ = lo;
    hi_ = hi;
    target_ = 0.5 * (lo + hi);
    const double radius = std::max(0.6, 0.5 * (hi - lo).norm());
    const double half_fov = 22.0 * M_PI / 180;  // vertical
    focal_ = 0.5 * height / std::tan(half_fov);
    const double aspect_fit = std::min(1.0, double(width) / height);
    const double dist = radius / std::sin(half_fov * aspect_fit) * 1.02;
    const double az = azimuth_deg * M_PI / 180, el = elevation_deg * M_PI / 180;
    eye_ = target_ + dist * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    forward_ = (target_ - eye_).normalized();
    right_ = forward_.cross(Eigen::Vector3d::UnitZ()).normalized();
    up_ = right_.cross(forward_);
  }

  // Pixel and depth; false behind the eye.
  bool Project(const Eigen::Vector3d& p, cv::Point2f* px, double* depth) const {
    const Eigen::Vector3d d = p - eye_;
    const double z = d.dot(forward_);
    if (z < 0.05) return false;
    px->x = static_cast<float>(0.5 * width_ + focal_ * d.dot(right_) / z);
    px->y = static_cast<float>(0.5 * height_ - focal_ * d.dot(up_) / z);
    if (depth) *depth = z;
    return true;
  }

  void DrawGrid(cv::Mat& img) const {
    const double extent = std::max(hi_.x() - lo_.x(), hi_.y() - lo_.y());
    double step = 0.25;
    for (double s : {0.25, 0.5, 1.0, 2.0, 5.0})
      if (extent / s <= 14) {
        step = s;
        break;
      }
    const double x0 = std::floor((lo_.x() - 0.5) / step) * step, x1 = std::ceil((hi_.x() + 0.5) / step) * step;
    const double y0 = std::floor((lo_.y() - 0.5) / step) * step, y1 = std::ceil((hi_.y() + 0.5) / step) * step;
    const cv::Scalar c(72, 72, 72);
    for (double x = x0; x <= x1 + 1e-9; x += step) Line(img, {x, y0, floor_z_}, {x, y1, floor_z_}, c, 1);
    for (double y = y0; y <= y1 + 1e-9; y += step) Line(img, {x0, y, floor_z_}, {x1, y, floor_z_}, c, 1);
  }

  void Line(cv::Mat& img, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const cv::Scalar& c,
            int thickness) const {
    cv::Point2f pa, pb;
    if (!Project(a, &pa, nullptr) || !Project(b, &pb, nullptr)) return;
    cv::line(img, pa, pb, c, thickness, cv::LINE_AA);
  }

  void DrawSkeleton(cv::Mat& img, const JointArray& a, int64_t f) const {
    struct Bone {
      double depth;
      int parent, child;
    };
    std::vector<Bone> bones;
    std::array<cv::Point2f, kNumJoints> px;
    std::array<bool, kNumJoints> ok{};
    std::array<double, kNumJoints> depth{};
    for (int j = 0; j < kNumJoints; ++j) {
      if (!FiniteJoint(a, f, j)) continue;
      const float* p = a.at(f, j);
      ok[j] = Project(Eigen::Vector3d(p[0], p[1], p[2]), &px[j], &depth[j]);
    }
    for (const auto& [p, c] : H36mBones())
      if (ok[p] && ok[c]) bones.push_back({0.5 * (depth[p] + depth[c]), p, c});
    std::sort(bones.begin(), bones.end(), [](const Bone& x, const Bone& y) { return x.depth > y.depth; });
    const int thick = std::max(2, height_ / 120);
    for (const Bone& b : bones) cv::line(img, px[b.parent], px[b.child], BoneColour(b.child), thick, cv::LINE_AA);
    for (int j = 0; j < kNumJoints; ++j)
      if (ok[j]) cv::circle(img, px[j], std::max(1, thick - 1), cv::Scalar(235, 235, 235), cv::FILLED, cv::LINE_AA);
    // Shadow of the root on the floor: where the person is over the grid.
    if (ok[kHip]) {
      const float* p = a.at(f, kHip);
      cv::Point2f s;
      if (Project(Eigen::Vector3d(p[0], p[1], floor_z_), &s, nullptr))
        cv::circle(img, s, thick + 1, cv::Scalar(110, 110, 110), cv::FILLED, cv::LINE_AA);
    }
  }

  void DrawCameras(cv::Mat& img, const std::vector<CameraGlyph>& cams) const {
    const cv::Scalar c(208, 128, 192);
    for (const CameraGlyph& g : cams) {
      for (const auto& l : g.lines) Line(img, {l[0], l[1], l[2]}, {l[3], l[4], l[5]}, c, 1);
      cv::Point2f p;
      if (Project(g.center, &p, nullptr))
        cv::putText(img, g.name, p + cv::Point2f(4, -4), cv::FONT_HERSHEY_SIMPLEX, 0.4, c, 1, cv::LINE_AA);
    }
  }

 private:
  int width_, height_;
  double floor_z_;
  double focal_ = 1;
  Eigen::Vector3d lo_, hi_, target_, eye_, forward_, right_, up_;
};

struct Panel3d {
  std::string label;
  JointArray pose;                   // display frame (Z up)
  std::vector<JointArray> others;    // further people, display frame
  std::vector<CameraGlyph> cameras;  // display frame
  std::unique_ptr<View3d> view;
};

// Floor height: 1st percentile of the feet (all joints when no foot is seen).
double FloorOf(const JointArray& a) {
  std::vector<double> feet, all;
  for (int64_t f = 0; f < a.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j) {
      if (!FiniteJoint(a, f, j)) continue;
      all.push_back(a(f, j, 2));
      if (j == kLFoot || j == kRFoot) feet.push_back(a(f, j, 2));
    }
  std::vector<double>& v = feet.empty() ? all : feet;
  return v.empty() ? 0.0 : Quantile(v, 0.01);
}

void SetUpView(Panel3d& p, int width, int height, const RenderOptions& o) {
  std::vector<Eigen::Vector3d> pts;
  for (int64_t f = 0; f < p.pose.frames; ++f)
    for (int j = 0; j < kNumJoints; ++j)
      if (FiniteJoint(p.pose, f, j)) pts.emplace_back(p.pose(f, j, 0), p.pose(f, j, 1), p.pose(f, j, 2));
  for (const JointArray& a : p.others)
    for (int64_t f = 0; f < a.frames; ++f)
      for (int j = 0; j < kNumJoints; ++j)
        if (FiniteJoint(a, f, j)) pts.emplace_back(a(f, j, 0), a(f, j, 1), a(f, j, 2));
  for (const CameraGlyph& g : p.cameras) pts.push_back(g.center);
  p.view = std::make_unique<View3d>(pts, width, height, o.azimuth_deg, o.elevation_deg, FloorOf(p.pose));
}

void Title(cv::Mat& img, const std::string& text, int line) {
  const double scale = std::max(0.45, img.rows / 900.0);
  const cv::Point org(8, static_cast<int>((line + 1) * 22 * scale / 0.5));
  cv::putText(img, text, org, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(img, text, org, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
}

// ---------------------------------------------------------------- 2D panel

struct Panel2d {
  std::string label;
  JointArray kp2d;  // (F,17,3) x px, y px, confidence
  // The camera's other tracked people (capture version 2), drawn in grey
  // under the main person, with their track ids.
  std::vector<PersonTrack> others;
  int image_width = 0, image_height = 0;
  std::unique_ptr<cv::VideoCapture> video;
  int64_t video_frames = -1;  // -1: unknown
  int64_t video_pos = 0;      // index of the next frame the capture returns
};

// One 2D skeleton (17 x 3 floats); grey: another person than the main one.
void DrawSkeleton2d(cv::Mat& panel, const float* kp, double sx, double sy, double min_conf, bool grey,
                    const std::string& tag) {
  std::array<cv::Point2f, kNumJoints> px;
  std::array<bool, kNumJoints> ok{};
  for (int j = 0; j < kNumJoints; ++j) {
    const float* k = kp + 3 * j;
    ok[j] = std::isfinite(k[0]) && std::isfinite(k[1]) && std::isfinite(k[2]) && k[2] >= min_conf;
    if (ok[j]) px[j] = cv::Point2f(static_cast<float>(k[0] * sx), static_cast<float>(k[1] * sy));
  }
  const int thick = std::max(2, panel.rows / 160);
  const cv::Scalar kGrey(150, 150, 150);
  for (const auto& [a, b] : H36mBones())
    if (ok[a] && ok[b]) cv::line(panel, px[a], px[b], grey ? kGrey : BoneColour(b), grey ? std::max(1, thick - 1) : thick, cv::LINE_AA);
  for (int j = 0; j < kNumJoints; ++j)
    if (ok[j]) cv::circle(panel, px[j], grey ? thick : thick + 1, grey ? kGrey : cv::Scalar(235, 235, 235), cv::FILLED, cv::LINE_AA);
  if (!tag.empty())
    for (int j = 0; j < kNumJoints; ++j)
      if (ok[j]) {
        cv::putText(panel, tag, px[j] + cv::Point2f(6.f, -6.f), cv::FONT_HERSHEY_SIMPLEX, std::max(0.4, panel.rows / 1400.0),
                    kGrey, 1, cv::LINE_AA);
        break;
      }
}

void Draw2d(cv::Mat& panel, const Panel2d& p, int64_t f, double min_conf, const cv::Mat* background) {
  if (background && !background->empty()) {
    cv::resize(*background, panel, panel.size(), 0, 0, cv::INTER_AREA);
  } else {
    panel.setTo(cv::Scalar(48, 48, 48));
  }
  const double s = double(panel.rows) / p.image_height;
  const double sx = double(panel.cols) / p.image_width;
  const float* main = p.kp2d.at(f, 0);
  for (const PersonTrack& t : p.others) {
    if (f < t.first_row || f >= t.first_row + t.kp2d_px.frames) continue;
    const float* k = t.kp2d_px.at(f - t.first_row, 0);
    // The main person's own detection is drawn below, in colour.
    bool same = true;
    for (int i = 0; i < 3 * kNumJoints && same; ++i)
      same = (std::isnan(k[i]) && std::isnan(main[i])) || k[i] == main[i];
    if (!same) DrawSkeleton2d(panel, k, sx, s, min_conf, true, "track " + std::to_string(t.id));
  }
  DrawSkeleton2d(panel, main, sx, s, min_conf, false, "");
}

// ---------------------------------------------------------------- writing

std::string EncodePng(const cv::Mat& img, const std::string& where) {
  std::vector<uchar> buf;
  TRIPOSE_CHECK(cv::imencode(".png", img, buf), where << ": PNG encoding failed");
  return std::string(buf.begin(), buf.end());
}

}  // namespace

void RenderOptions::Check() const {
  TRIPOSE_CHECK(people.empty() || !pose3d.empty(), "render: further people (--person, --people) need --pose3d");
  TRIPOSE_CHECK(!pose3d.empty() || !gt3d.empty() || !capture.empty() || !kp2d.empty(),
                "render: nothing to draw; give --pose3d, --gt3d, or 2D keypoints (--capture or --kp2d)");
  TRIPOSE_CHECK(!out.empty() || !stills_dir.empty() || !html.empty(),
                "render: no output; give --out VIDEO, --stills DIR and/or --html FILE");
  TRIPOSE_CHECK(capture.empty() || kp2d.empty(), "render: give --capture or --kp2d, not both");
  TRIPOSE_CHECK(video.empty() || !capture.empty() || !kp2d.empty(),
                "render: --video draws 2D keypoints over its frames; give --capture (or --kp2d) too");
  TRIPOSE_CHECK(cameras.empty() || !pose3d.empty(),
                "render: --cameras is drawn with --pose3d (same frame); give --pose3d");
  TRIPOSE_CHECK(panel_height == 0 || (panel_height >= 64 && panel_height <= 4096),
                "render: --height must be 0 (automatic) or in [64, 4096], got " << panel_height);
  TRIPOSE_CHECK(stride >= 1, "render: --stride must be >= 1, got " << stride);
  TRIPOSE_CHECK(max_frames >= 0, "render: --max-frames must be >= 0");
  TRIPOSE_CHECK(fps >= 0 && std::isfinite(fps), "render: --fps must be >= 0");
  TRIPOSE_CHECK(min_confidence >= 0 && min_confidence <= 1, "render: --min-confidence must be in [0, 1]");
  TRIPOSE_CHECK(elevation_deg > -89 && elevation_deg < 89, "render: --elevation must be in (-89, 89) degrees");
  if (!out.empty()) {
    const std::string ext = Extension(out);
    TRIPOSE_CHECK(ext != ".gif",
                  out << ": GIF output is not available (OpenCV 4.6 has no GIF writer); use .mp4 or .avi");
    TRIPOSE_CHECK(ext == ".mp4" || ext == ".avi", out << ": the video must be .mp4 or .avi, got '" << ext << "'");
  }
  for (int64_t f : still_frames) TRIPOSE_CHECK(f >= 0, "render: --still-frames must be >= 0, got " << f);
}

std::string RenderResult::BriefReport() const {
  std::ostringstream os;
  if (!video_path.empty() || !still_paths.empty()) {
    os << "rendered " << frames_rendered << " of " << frames_in << " frames";
    if (frame_width > 0) os << " (" << frame_width << "x" << frame_height << ")";
    os << '\n';
  } else {
    os << frames_in << " frames\n";
  }
  if (!video_path.empty()) os << "  video (" << video_codec << "): " << video_path << '\n';
  for (const std::string& s : still_paths) os << "  still: " << s << '\n';
  if (!html_path.empty()) os << "  viewer: " << html_path << '\n';
  return os.str();
}

RenderResult RunRenderImpl(const RenderOptions& o) {
  o.Check();
  // One render per video at a time; partial videos of killed renders go.
  std::unique_ptr<FolderLock> lock;
  if (!o.out.empty()) {
    lock = std::make_unique<FolderLock>(o.out, "render");
    RemoveStaleTempSiblings(o.out);
  }
  RenderResult r;
  const UpAxis up = o.up;
  const UpAxis gt_up = o.gt_up.value_or(up);

  // ---- inputs
  std::vector<Panel3d> panels3d;
  if (!o.pose3d.empty()) {
    Panel3d p;
    p.label = o.pose3d_label;
    const JointArray raw = ReadJointArray(o.pose3d, 3);
    const Eigen::Matrix3d display_from_input = ZUpFromPoses(up, raw);
    p.pose = RotatePoses(raw, display_from_input);
    for (const std::string& path : o.people) {
      const JointArray other = ReadJointArray(path, 3);
      TRIPOSE_CHECK(other.frames == raw.frames, path << ": has " << other.frames << " frames, --pose3d " << o.pose3d
                                                     << " has " << raw.frames << " (people of one sequence)");
      p.others.push_back(RotatePoses(other, display_from_input));
    }
    if (!o.cameras.empty()) {
      const RigFile rig = ReadCamerasFile(o.cameras);
      // Frustum depth: a tenth of the rig's spread (at least 15 cm).
      double spread = 0;
      for (const Camera& a : rig.cameras)
        for (const Camera& b : rig.cameras) spread = std::max(spread, (a.CenterInWorld() - b.CenterInWorld()).norm());
      p.cameras = RigGlyphs(rig, display_from_input, std::max(0.15, 0.1 * spread));
    }
    panels3d.push_back(std::move(p));
  }
  if (!o.gt3d.empty()) {
    Panel3d p;
    p.label = o.gt3d_label;
    const JointArray raw = ReadJointArray(o.gt3d, 3);
    p.pose = RotatePoses(raw, ZUpFromPoses(gt_up, raw));
    panels3d.push_back(std::move(p));
  }
  std::optional<Panel2d> panel2d;
  double capture_fps = 0;
  if (!o.capture.empty() || !o.kp2d.empty()) {
    Panel2d p;
    if (!o.capture.empty()) {
      const Capture cap = ReadCapture(o.capture);
      capture_fps = cap.fps;
      const int s = o.seq.empty() ? 0 : cap.SequenceIndex(o.seq);
      TRIPOSE_CHECK(s >= 0 && s < static_cast<int>(cap.sequences.size()),
                    o.capture << ": no sequence '" << o.seq << "' in capture.json");
      const int c = o.camera.empty() ? 0 : cap.CameraIndex(o.camera);
      TRIPOSE_CHECK(c >= 0 && c < static_cast<int>(cap.cameras.size()),
                    o.capture << ": no camera '" << o.camera << "' in capture.json");
      p.kp2d = cap.LoadKeypoints(s, c);
      if (o.people_2d && cap.HasPeople()) p.others = cap.LoadPeople(s, c);
      p.image_width = cap.cameras[c].width;
      p.image_height = cap.cameras[c].height;
      p.label = cap.sequences[s].name + " / " + cap.cameras[c].name;
    } else {
      p.kp2d = ReadJointArray(o.kp2d, 3);
      p.label = std::filesystem::path(o.kp2d).filename().string();
    }
    if (!o.video.empty()) {
      TRIPOSE_CHECK(PathExists(o.video), o.video << ": video not found");
      p.video = std::make_unique<cv::VideoCapture>(o.video);
      TRIPOSE_CHECK(p.video->isOpened(), o.video << ": OpenCV cannot open this video");
      const double n = p.video->get(cv::CAP_PROP_FRAME_COUNT);
      p.video_frames = n > 0 ? static_cast<int64_t>(n) : -1;
      const int vw = static_cast<int>(p.video->get(cv::CAP_PROP_FRAME_WIDTH));
      const int vh = static_cast<int>(p.video->get(cv::CAP_PROP_FRAME_HEIGHT));
      if (vw > 0 && vh > 0) {
        // Keypoints are in the camera's pixels; a video of another size is
        // scaled to it (the Pose2Sim demo's 1080-wide videos vs 1088 in its TOML).
        if (p.image_width <= 0 || p.image_height <= 0) {
          p.image_width = vw;
          p.image_height = vh;
        }
      }
    }
    if (p.image_width <= 0 || p.image_height <= 0) {
      // No size known: the keypoints' extent plus a margin.
      float mx = 1, my = 1;
      for (int64_t f = 0; f < p.kp2d.frames; ++f)
        for (int j = 0; j < kNumJoints; ++j) {
          const float* k = p.kp2d.at(f, j);
          if (std::isfinite(k[0]) && std::isfinite(k[1])) {
            mx = std::max(mx, k[0]);
            my = std::max(my, k[1]);
          }
        }
      p.image_width = static_cast<int>(std::ceil(mx * 1.1));
      p.image_height = static_cast<int>(std::ceil(my * 1.1));
    }
    panel2d = std::move(p);
  }
  // The frame rate: --fps, else the capture's, else the video's, else the
  // capture that the --pose3d triangulation names (TRIANG/<seq>/... next to
  // TRIANG/triangulation.json), else 50, said.
  double fps = o.fps > 0 ? o.fps : capture_fps;
  if (!(fps > 0) && panel2d && panel2d->video) {
    const double v = panel2d->video->get(cv::CAP_PROP_FPS);
    if (std::isfinite(v) && v > 0 && v <= 1000) fps = v;
  }
  if (!(fps > 0) && !o.pose3d.empty()) {
    const std::filesystem::path tri = std::filesystem::path(o.pose3d).parent_path().parent_path() / "triangulation.json";
    std::error_code ec;
    if (std::filesystem::exists(tri, ec)) {
      try {
        const Json j = ReadJsonFile(tri.string());
        if (j.contains("capture") && j["capture"].is_string()) fps = ReadCapture(j["capture"].get<std::string>()).fps;
      } catch (const Error&) {
        fps = 0;  // the capture moved: fall through to the default
      }
    }
  }
  if (!(fps > 0)) {
    fps = 50.0;
    r.fps = fps;
    if (!o.out.empty())
      std::cerr << "tripose render: no --fps, capture, video or triangulation tells the frame rate: the video plays "
                   "at 50 fps\n";
  }
  r.fps = fps;

  // ---- frames: the shortest input
  int64_t frames = std::numeric_limits<int64_t>::max();
  for (const Panel3d& p : panels3d) frames = std::min(frames, p.pose.frames);
  if (panel2d) {
    frames = std::min(frames, panel2d->kp2d.frames);
    if (panel2d->video_frames > 0) frames = std::min(frames, panel2d->video_frames);
  }
  TRIPOSE_CHECK(frames > 0 && frames != std::numeric_limits<int64_t>::max(), "render: the inputs have no frames");
  r.frames_in = frames;
  const int64_t last = o.max_frames > 0 ? std::min(frames, o.max_frames) : frames;

  // ---- the HTML viewer
  if (!o.html.empty()) {
    TRIPOSE_CHECK(!panels3d.empty(), "render --html: the viewer plays 3D sequences; give --pose3d and/or --gt3d");
    ViewerInput vi;
    vi.title = o.html_title;
    vi.fps = fps;
    vi.azimuth_deg = o.azimuth_deg;
    vi.elevation_deg = o.elevation_deg;
    for (const Panel3d& p : panels3d) {
      vi.sequences.push_back({p.label, p.pose});
      for (size_t k = 0; k < p.others.size(); ++k)
        vi.sequences.push_back({p.label + ", person " + std::to_string(k + 1), p.others[k]});
    }
    vi.cameras = panels3d.front().cameras;
    WriteFileAtomic(o.html, BuildViewerHtml(vi));
    r.html_path = o.html;
  }
  if (o.out.empty() && o.stills_dir.empty()) return r;

  // ---- layout
  // Automatic height: the camera's own resolution for the 2D panel (so that
  // a 1080x1920 camera is not drawn at 272x480), capped at 1080 px.
  const int H = Even(o.panel_height > 0 ? o.panel_height
                                        : (panel2d ? std::min(1080, std::max(64, panel2d->image_height)) : 480));
  int width2d = 0;
  if (panel2d) width2d = Even(double(H) * panel2d->image_width / panel2d->image_height);
  const int width3d = Even(H * 4.0 / 3.0);
  for (Panel3d& p : panels3d) SetUpView(p, width3d, H, o);
  const int W = width2d + width3d * static_cast<int>(panels3d.size());
  r.frame_width = W;
  r.frame_height = H;

  std::vector<int64_t> stills = o.still_frames;
  if (!o.stills_dir.empty() && stills.empty()) stills = {0, (last - 1) / 2, last - 1};
  std::sort(stills.begin(), stills.end());
  stills.erase(std::unique(stills.begin(), stills.end()), stills.end());
  for (int64_t s : stills)
    TRIPOSE_CHECK(s < frames, "render: still frame " << s << " is past the last frame " << frames - 1);

  // ---- video writer (to a temporary name, renamed at the end)
  cv::VideoWriter writer;
  std::string video_path, tmp_video;
  if (!o.out.empty()) {
    const double out_fps = fps / o.stride;
    MakeDirs(DirName(o.out));
    auto try_open = [&](const std::string& path, const char* codec) {
      const std::string ext = Extension(path);
      tmp_video = path.substr(0, path.size() - ext.size()) + ".tmp." + std::to_string(::getpid()) + ext;
      const int fourcc = cv::VideoWriter::fourcc(codec[0], codec[1], codec[2], codec[3]);
      if (writer.open(tmp_video, cv::CAP_FFMPEG, fourcc, out_fps, cv::Size(W, H), true) ||
          writer.open(tmp_video, fourcc, out_fps, cv::Size(W, H), true)) {
        video_path = path;
        r.video_codec = codec;
        return true;
      }
      std::error_code ec;
      std::filesystem::remove(tmp_video, ec);
      return false;
    };
    bool ok = false;
    if (Extension(o.out) == ".mp4") {
      // H.264 ('avc1', FFmpeg's libx264) first: browsers and most players
      // read it; MPEG-4 part 2 ('mp4v') they do not.
      ok = try_open(o.out, "avc1");
      if (!ok) {
        ok = try_open(o.out, "mp4v");
        if (ok)
          std::cerr << "tripose render: this OpenCV/FFmpeg cannot write H.264 ('avc1'); wrote MPEG-4 part 2 ('mp4v'), "
                       "which web browsers do not play\n";
      }
      if (!ok) {
        const std::string avi = o.out.substr(0, o.out.size() - 4) + ".avi";
        std::cerr << "tripose render: cannot write MP4 ('avc1' or 'mp4v') with this OpenCV; writing MJPG to " << avi
                  << "\n";
        ok = try_open(avi, "MJPG");
      }
    } else {
      ok = try_open(o.out, "MJPG");
    }
    TRIPOSE_CHECK(ok, o.out << ": OpenCV cannot open a video writer (avc1/mp4v/MJPG)");
  }

  // ---- frames
  cv::Mat frame(H, W, CV_8UC3), video_frame;
  auto draw_frame = [&](int64_t f, const cv::Mat* background) {
    frame.setTo(Bgr(kRenderBackgroundBgr));
    int x = 0;
    if (panel2d) {
      cv::Mat roi = frame(cv::Rect(x, 0, width2d, H));
      Draw2d(roi, *panel2d, f, o.min_confidence, background);
      Title(roi, panel2d->label, 0);
      x += width2d;
    }
    for (Panel3d& p : panels3d) {
      cv::Mat roi = frame(cv::Rect(x, 0, width3d, H));
      p.view->DrawGrid(roi);
      p.view->DrawCameras(roi, p.cameras);
      for (const JointArray& other : p.others) p.view->DrawSkeleton(roi, other, f);
      p.view->DrawSkeleton(roi, p.pose, f);
      bool any = false;
      for (int j = 0; j < kNumJoints && !any; ++j) any = FiniteJoint(p.pose, f, j);
      Title(roi, p.label + (any ? "" : "  (no pose)"), 0);
      x += width3d;
    }
    Title(frame, "frame " + std::to_string(f) + " / " + std::to_string(frames - 1), 1);
  };
  auto write_still = [&](int64_t f) {
    const std::string path = JoinPath(o.stills_dir, "frame_" + std::to_string(f) + ".png");
    WriteFileAtomic(path, EncodePng(frame, path));
    r.still_paths.push_back(path);
  };
  std::vector<bool> still_done(stills.size(), false);
  if (writer.isOpened()) {
    ProgressOptions po;
    if (!o.progress) po.style = ProgressOptions::Style::kSilent;
    ProgressBar bar("render", std::max<int64_t>(1, (last + o.stride - 1) / o.stride), po);
    for (int64_t f = 0; f < last; f += o.stride) {
      const cv::Mat* bg = nullptr;
      if (panel2d && panel2d->video) {
        // Sequential decoding: skip (grab) up to frame f, then read it.
        while (panel2d->video_pos < f && panel2d->video->grab()) ++panel2d->video_pos;
        if (panel2d->video_pos == f && panel2d->video->read(video_frame)) {
          ++panel2d->video_pos;
          bg = &video_frame;
        }
      }
      draw_frame(f, bg);
      writer.write(frame);
      ++r.frames_rendered;
      bar.Update(r.frames_rendered);
      const auto it = std::lower_bound(stills.begin(), stills.end(), f);
      if (it != stills.end() && *it == f) {
        write_still(f);
        still_done[it - stills.begin()] = true;
      }
    }
  }
  // Stills not on the video's frames (or without a video): drawn on their own.
  for (size_t i = 0; i < stills.size(); ++i) {
    if (still_done[i]) continue;
    const int64_t f = stills[i];
    cv::Mat bg;
    if (panel2d && panel2d->video) {
      panel2d->video->set(cv::CAP_PROP_POS_FRAMES, double(f));
      panel2d->video_pos = -1;  // position no longer tracked
      if (!panel2d->video->read(bg)) bg.release();
    }
    draw_frame(f, bg.empty() ? nullptr : &bg);
    write_still(f);
  }
  if (writer.isOpened()) {
    writer.release();
    std::error_code ec;
    std::filesystem::rename(tmp_video, video_path, ec);
    TRIPOSE_CHECK(!ec, video_path << ": cannot move the finished video into place (" << ec.message() << ")");
    r.video_path = video_path;
  }
  return r;
}

}  // namespace tripose
