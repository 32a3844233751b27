#include "tripose/io/people_tracking.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "tripose/core/assignment.h"
#include "tripose/core/error.h"
#include "tripose/io/detections.h"

namespace tripose {

namespace {

constexpr int kMinSharedJoints = 3;
constexpr double kMinPersonSizePx = 20.0;
constexpr int kMaxPredictionFrames = 3;

struct Box2 {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool valid = false;
  double Diagonal() const { return valid ? std::hypot(x1 - x0, y1 - y0) : 0.0; }
  double Area() const { return valid ? (x1 - x0) * (y1 - y0) : 0.0; }
  double Cx() const { return 0.5 * (x0 + x1); }
  double Cy() const { return 0.5 * (y0 + y1); }
};

bool Present(const float* kp, int j, float min_confidence) {
  return kp[3 * j + 2] > min_confidence && std::isfinite(kp[3 * j]) && std::isfinite(kp[3 * j + 1]);
}

Box2 BoxOf(const std::vector<float>& kp) {
  const Box b = PersonBox(kp);  // detections.h
  return {b.x0, b.y0, b.x1, b.y1, b.valid};
}

struct ActiveTrack {
  int creation = 0;
  int64_t first_row = 0;
  int64_t last_row = 0;
  std::vector<float> rows;                 // (last_row - first_row + 1) * 51
  std::vector<float> last;                 // 51: the last detection (cleaned)
  std::vector<float> velocity;             // 34: px per frame, per joint
  std::vector<char> has_velocity;          // 17
  Box2 box;
  int64_t source_id = -1;
  int64_t detected = 0;
};

// The cleaned detection: missing joints (NaN, NaN, 0).
std::vector<float> Clean(const std::vector<float>& kp, float min_confidence) {
  std::vector<float> out(3 * kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    if (Present(kp.data(), j, min_confidence)) {
      out[3 * j] = kp[3 * j];
      out[3 * j + 1] = kp[3 * j + 1];
      out[3 * j + 2] = std::min(1.f, kp[3 * j + 2]);
    } else {
      out[3 * j] = out[3 * j + 1] = std::numeric_limits<float>::quiet_NaN();
      out[3 * j + 2] = 0.f;
    }
  }
  return out;
}

double Cost(const ActiveTrack& t, const std::vector<float>& det, const Box2& det_box, int64_t row) {
  const int64_t ahead = std::min<int64_t>(row - t.last_row, kMaxPredictionFrames);
  const double s = std::max({t.box.Diagonal(), det_box.Diagonal(), kMinPersonSizePx});
  double wsum = 0.0, dsum = 0.0;
  int shared = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    if (!(t.last[3 * j + 2] > 0.f) || !(det[3 * j + 2] > 0.f)) continue;
    double px = t.last[3 * j], py = t.last[3 * j + 1];
    if (t.has_velocity[j]) {
      px += ahead * t.velocity[2 * j];
      py += ahead * t.velocity[2 * j + 1];
    }
    const double w = std::min(t.last[3 * j + 2], det[3 * j + 2]);
    dsum += w * std::hypot(det[3 * j] - px, det[3 * j + 1] - py);
    wsum += w;
    ++shared;
  }
  if (shared >= kMinSharedJoints && wsum > 0) return dsum / wsum / s;
  if (!t.box.valid || !det_box.valid) return std::numeric_limits<double>::infinity();
  return std::hypot(t.box.Cx() - det_box.Cx(), t.box.Cy() - det_box.Cy()) / s;
}

void Append(ActiveTrack* t, const std::vector<float>& det, const Box2& box, int64_t row, int64_t source_id) {
  // Missing rows for the gap.
  for (int64_t r = t->last_row + 1; r < row; ++r)
    for (int j = 0; j < kNumJoints; ++j) {
      t->rows.push_back(std::numeric_limits<float>::quiet_NaN());
      t->rows.push_back(std::numeric_limits<float>::quiet_NaN());
      t->rows.push_back(0.f);
    }
  const double dt = static_cast<double>(row - t->last_row);
  for (int j = 0; j < kNumJoints; ++j) {
    if (det[3 * j + 2] > 0.f && t->last[3 * j + 2] > 0.f) {
      t->velocity[2 * j] = static_cast<float>((det[3 * j] - t->last[3 * j]) / dt);
      t->velocity[2 * j + 1] = static_cast<float>((det[3 * j + 1] - t->last[3 * j + 1]) / dt);
      t->has_velocity[j] = 1;
    } else if (det[3 * j + 2] > 0.f) {
      t->has_velocity[j] = 0;
    }
  }
  // Joints the detection lacks keep their last position for prediction.
  for (int j = 0; j < kNumJoints; ++j)
    if (det[3 * j + 2] > 0.f) std::copy(det.begin() + 3 * j, det.begin() + 3 * j + 3, t->last.begin() + 3 * j);
  t->rows.insert(t->rows.end(), det.begin(), det.end());
  t->last_row = row;
  t->box = box;
  t->source_id = source_id;
  ++t->detected;
}

}  // namespace

void TrackingOptions::Check() const {
  TRIPOSE_CHECK(max_gap >= 0 && max_gap <= 1000000, "tracking: max_gap must be in [0, 1e6] frames, got " << max_gap);
  TRIPOSE_CHECK(std::isfinite(gate) && gate > 0, "tracking: gate must be positive, got " << gate);
  TRIPOSE_CHECK(max_people >= 1 && max_people <= 10000, "tracking: max_people must be in [1, 10000], got " << max_people);
  TRIPOSE_CHECK(std::isfinite(min_confidence) && min_confidence >= 0 && min_confidence < 1,
                "tracking: min_confidence must be in [0, 1), got " << min_confidence);
}

std::string TrackingStats::BriefReport() const {
  std::ostringstream os;
  os << tracks << " tracks (" << single_frame_tracks << " of one frame) from " << detections << " detections in "
     << frames << " frames; up to " << max_people_in_frame << " people in a frame, several in " << frames_with_several
     << ", nobody in " << frames_without_people;
  if (detections_dropped) os << "; " << detections_dropped << " detections over the per-frame cap dropped";
  if (empty_detections) os << "; " << empty_detections << " empty detections ignored";
  if (source_ids_used || source_id_jumps)
    os << "; detector ids followed " << source_ids_used << " times, " << source_id_jumps << " id jumps refused";
  return os.str();
}

void TrackingStats::Add(const TrackingStats& o) {
  frames += o.frames;
  detections += o.detections;
  detections_dropped += o.detections_dropped;
  empty_detections += o.empty_detections;
  frames_without_people += o.frames_without_people;
  frames_with_several += o.frames_with_several;
  max_people_in_frame = std::max(max_people_in_frame, o.max_people_in_frame);
  tracks += o.tracks;
  single_frame_tracks += o.single_frame_tracks;
  source_id_jumps += o.source_id_jumps;
  source_ids_used += o.source_ids_used;
}

PeopleTracks TrackPeople(const std::vector<TrackerFrame>& frames, int64_t rows, const TrackingOptions& options) {
  options.Check();
  TRIPOSE_CHECK(rows >= 0, "tracking: rows must be >= 0");
  PeopleTracks out;
  TrackingStats& st = out.stats;
  std::vector<ActiveTrack> active, finished;
  int creation = 0;
  int64_t previous_row = -1;
  for (const TrackerFrame& frame : frames) {
    TRIPOSE_CHECK(frame.row > previous_row && frame.row < rows,
                  "tracking: frame rows must increase and stay below " << rows << " (row " << frame.row << " after "
                                                                       << previous_row << ")");
    previous_row = frame.row;
    ++st.frames;
    // The frame's usable detections.
    struct Det {
      std::vector<float> kp;
      Box2 box;
      int64_t source_id;
      double size_score;
    };
    std::vector<Det> dets;
    for (const TrackerDetection& d : frame.people) {
      TRIPOSE_CHECK(d.kp.size() == 3 * kNumJoints, "tracking: a detection must have 17 x 3 numbers");
      Det e{Clean(d.kp, options.min_confidence), {}, d.source_id, 0.0};
      e.box = BoxOf(e.kp);
      if (!e.box.valid) {
        ++st.empty_detections;
        continue;
      }
      double conf = 0.0;
      for (int j = 0; j < kNumJoints; ++j) conf += e.kp[3 * j + 2];
      e.size_score = std::max(e.box.Area(), 1.0) * conf / kNumJoints;
      dets.push_back(std::move(e));
    }
    if (static_cast<int>(dets.size()) > options.max_people) {
      std::stable_sort(dets.begin(), dets.end(), [](const Det& a, const Det& b) { return a.size_score > b.size_score; });
      st.detections_dropped += static_cast<int64_t>(dets.size()) - options.max_people;
      dets.resize(options.max_people);
    }
    st.detections += static_cast<int64_t>(dets.size());
    st.max_people_in_frame = std::max(st.max_people_in_frame, static_cast<int>(dets.size()));
    if (dets.empty()) ++st.frames_without_people;
    if (dets.size() > 1) ++st.frames_with_several;

    // Retire the tracks unseen for longer than max_gap.
    for (size_t t = 0; t < active.size();) {
      if (frame.row - active[t].last_row - 1 > options.max_gap) {
        finished.push_back(std::move(active[t]));
        active.erase(active.begin() + static_cast<std::ptrdiff_t>(t));
      } else {
        ++t;
      }
    }
    const int nt = static_cast<int>(active.size()), nd = static_cast<int>(dets.size());
    std::vector<double> cost(static_cast<size_t>(nt) * nd, std::numeric_limits<double>::infinity());
    std::vector<char> by_id(static_cast<size_t>(nt) * nd, 0);
    // Per detection: a track with its detector id exists (1) and one passes the gate (2).
    std::vector<int> id_state(nd, 0);
    // The gate widens with the frames a track went unseen.
    auto gate_of = [&](int t) {
      return options.gate * (1.0 + 0.25 * static_cast<double>(frame.row - active[t].last_row - 1));
    };
    for (int t = 0; t < nt; ++t) {
      const double gate = gate_of(t);
      for (int d = 0; d < nd; ++d) {
        const double c = Cost(active[t], dets[d].kp, dets[d].box, frame.row);
        const bool same_id =
            options.use_source_ids && dets[d].source_id >= 0 && dets[d].source_id == active[t].source_id;
        if (same_id) id_state[d] = std::max(id_state[d], c <= gate ? 2 : 1);
        if (c <= gate) {
          cost[static_cast<size_t>(t) * nd + d] = c;
          by_id[static_cast<size_t>(t) * nd + d] = same_id ? 1 : 0;
        }
      }
    }
    for (int d = 0; d < nd; ++d) st.source_id_jumps += id_state[d] == 1 ? 1 : 0;
    // A matching cascade: the tracks seen most recently choose first (a
    // Hungarian among the tracks of one gap on the detections left), so
    // that a track back from an occlusion never takes a detection from the
    // track that saw it a frame ago.
    std::vector<int> assigned(nt, -1);
    {
      std::vector<int64_t> gaps;
      for (int t = 0; t < nt; ++t) gaps.push_back(frame.row - active[t].last_row - 1);
      std::sort(gaps.begin(), gaps.end());
      gaps.erase(std::unique(gaps.begin(), gaps.end()), gaps.end());
      std::vector<char> used(nd, 0);
      // A detector id that continues a track (within the gate) goes first.
      for (int t = 0; t < nt; ++t)
        for (int d = 0; d < nd && assigned[t] < 0; ++d)
          if (by_id[static_cast<size_t>(t) * nd + d] && !used[d]) {
            assigned[t] = d;
            used[d] = 1;
          }
      for (int64_t gap : gaps) {
        std::vector<int> group, free_dets;
        for (int t = 0; t < nt; ++t)
          if (assigned[t] < 0 && frame.row - active[t].last_row - 1 == gap) group.push_back(t);
        for (int d = 0; d < nd; ++d)
          if (!used[d]) free_dets.push_back(d);
        if (free_dets.empty()) break;
        std::vector<double> sub(group.size() * free_dets.size());
        for (size_t i = 0; i < group.size(); ++i)
          for (size_t k = 0; k < free_dets.size(); ++k)
            sub[i * free_dets.size() + k] = cost[static_cast<size_t>(group[i]) * nd + free_dets[k]];
        const std::vector<int> g = MinCostAssignment(sub, static_cast<int>(group.size()), static_cast<int>(free_dets.size()));
        for (size_t i = 0; i < group.size(); ++i)
          if (g[i] >= 0) {
            assigned[group[i]] = free_dets[g[i]];
            used[free_dets[g[i]]] = 1;
          }
      }
    }
    std::vector<char> taken(nd, 0);
    for (int t = 0; t < nt; ++t) {
      const int d = assigned[t];
      if (d < 0) continue;
      taken[d] = 1;
      if (by_id[static_cast<size_t>(t) * nd + d]) ++st.source_ids_used;
      Append(&active[t], dets[d].kp, dets[d].box, frame.row, dets[d].source_id);
    }
    for (int d = 0; d < nd; ++d) {
      if (taken[d]) continue;
      ActiveTrack t;
      t.creation = creation++;
      t.first_row = frame.row;
      t.last_row = frame.row;
      t.rows = dets[d].kp;
      t.last = dets[d].kp;
      t.velocity.assign(2 * kNumJoints, 0.f);
      t.has_velocity.assign(kNumJoints, 0);
      t.box = dets[d].box;
      t.source_id = dets[d].source_id;
      t.detected = 1;
      active.push_back(std::move(t));
    }
  }
  for (ActiveTrack& t : active) finished.push_back(std::move(t));
  std::sort(finished.begin(), finished.end(), [](const ActiveTrack& a, const ActiveTrack& b) {
    return a.first_row != b.first_row ? a.first_row < b.first_row : a.creation < b.creation;
  });
  for (ActiveTrack& t : finished) {
    PersonTrack p;
    p.id = static_cast<int>(out.tracks.size());
    p.first_row = t.first_row;
    p.kp2d_px.frames = t.last_row - t.first_row + 1;
    p.kp2d_px.data = std::move(t.rows);
    if (t.detected == 1) ++st.single_frame_tracks;
    out.tracks.push_back(std::move(p));
  }
  st.tracks = static_cast<int64_t>(out.tracks.size());
  return out;
}

}  // namespace tripose
