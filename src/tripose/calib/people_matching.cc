#include "tripose/calib/people_matching.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "tripose/core/assignment.h"
#include "tripose/core/error.h"
#include "tripose/geometry/epipolar.h"

namespace tripose {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct NormPoint {
  double x = 0, y = 0, w = 0;  // w = 0: not usable
};

// A track in normalised coordinates: rows x 17.
struct NormTrack {
  int64_t first_row = 0, end_row = 0;
  double size_px = 0;          // median box diagonal over the detected rows
  std::vector<float> row_size; // per row: the box diagonal, px (0: not detected)
  std::vector<NormPoint> pts;
  std::vector<char> detected;  // per row
  const NormPoint* row(int64_t r) const { return pts.data() + (r - first_row) * kNumJoints; }
  bool Detected(int64_t r) const { return r >= first_row && r < end_row && detected[r - first_row]; }
};

NormTrack Normalise(const Camera& cam, const PersonTrack& t, double min_conf) {
  NormTrack n;
  n.first_row = t.first_row;
  n.end_row = t.end_row();
  n.pts.resize(static_cast<size_t>(t.kp2d_px.frames) * kNumJoints);
  n.detected.assign(static_cast<size_t>(t.kp2d_px.frames), 0);
  n.row_size.assign(static_cast<size_t>(t.kp2d_px.frames), 0.f);
  std::vector<double> sizes;
  for (int64_t r = 0; r < t.kp2d_px.frames; ++r) {
    double x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
    for (int j = 0; j < kNumJoints; ++j) {
      const float* p = t.kp2d_px.at(r, j);
      if (!(p[2] > 0.f) || !std::isfinite(p[0]) || !std::isfinite(p[1])) continue;
      x0 = std::min(x0, double(p[0]));
      x1 = std::max(x1, double(p[0]));
      y0 = std::min(y0, double(p[1]));
      y1 = std::max(y1, double(p[1]));
    }
    if (x1 >= x0) {
      n.row_size[r] = static_cast<float>(std::hypot(x1 - x0, y1 - y0));
      sizes.push_back(n.row_size[r]);
    }
  }
  if (!sizes.empty()) {
    std::nth_element(sizes.begin(), sizes.begin() + static_cast<std::ptrdiff_t>(sizes.size() / 2), sizes.end());
    n.size_px = sizes[sizes.size() / 2];
  }
  for (int64_t r = 0; r < t.kp2d_px.frames; ++r)
    for (int j = 0; j < kNumJoints; ++j) {
      const float* p = t.kp2d_px.at(r, j);
      if (!(p[2] > 0.f) || !std::isfinite(p[0]) || !std::isfinite(p[1])) continue;
      n.detected[r] = 1;
      if (p[2] < min_conf) continue;
      const Eigen::Vector2d x = cam.PixelToNormalized({p[0], p[1]});
      if (!x.allFinite()) continue;
      n.pts[r * kNumJoints + j] = {x.x(), x.y(), std::min(1.0, static_cast<double>(p[2]))};
    }
  return n;
}

struct Corr {
  std::vector<Eigen::Vector2d> xa, xb;
  std::vector<double> w;
  std::vector<int> joint;
  int64_t rows = 0;  // shared detected rows
  int distinct = 0;  // correspondences at least `spacing` apart from every other of their joint (in a or b)
};

// How many correspondences stay when those within `spacing` (normalised) of
// an earlier one of the same joint, in both views, are dropped: a person
// who stands still gives about 17, whatever the number of frames.
int DistinctCount(const Corr& c, double spacing) {
  std::vector<std::vector<int>> kept(kNumJoints);
  int n = 0;
  for (size_t i = 0; i < c.xa.size(); ++i) {
    bool near = false;
    for (int k : kept[c.joint[i]])
      if ((c.xa[i] - c.xa[k]).norm() < spacing && (c.xb[i] - c.xb[k]).norm() < spacing) {
        near = true;
        break;
      }
    if (near) continue;
    kept[c.joint[i]].push_back(static_cast<int>(i));
    ++n;
  }
  return n;
}

Corr Correspondences(const NormTrack& a, const NormTrack& b, int max_frames) {
  Corr c;
  const int64_t lo = std::max(a.first_row, b.first_row), hi = std::min(a.end_row, b.end_row);
  std::vector<int64_t> shared;
  for (int64_t r = lo; r < hi; ++r)
    if (a.Detected(r) && b.Detected(r)) shared.push_back(r);
  c.rows = static_cast<int64_t>(shared.size());
  const int64_t n = c.rows, take = std::min<int64_t>(n, max_frames);
  for (int64_t i = 0; i < take; ++i) {
    const int64_t r = shared[static_cast<size_t>(take == n ? i : (i * n) / take)];
    const NormPoint* pa = a.row(r);
    const NormPoint* pb = b.row(r);
    for (int j = 0; j < kNumJoints; ++j) {
      if (!(pa[j].w > 0) || !(pb[j].w > 0)) continue;
      c.xa.emplace_back(pa[j].x, pa[j].y);
      c.xb.emplace_back(pb[j].x, pb[j].y);
      c.w.push_back(std::min(pa[j].w, pb[j].w));
      c.joint.push_back(j);
    }
  }
  return c;
}

struct Candidate {
  int ta = 0, tb = 0;
  Corr corr;
  double threshold = 0;  // normalised: max(threshold_px, share x person size) / focal
};

// Weighted inliers and their share under E (threshold in normalised units).
void ScoreUnder(const Eigen::Matrix3d& E, const Corr& c, double th, double* inliers, double* ratio) {
  const double th2 = th * th;
  double in = 0, all = 0;
  for (size_t i = 0; i < c.xa.size(); ++i) {
    all += c.w[i];
    const double e2 = SampsonErrorSq(E, c.xa[i], c.xb[i]);
    if (std::isfinite(e2) && e2 <= th2) in += c.w[i];
  }
  *inliers = in;
  *ratio = all > 0 ? in / all : 0.0;
}

bool RangesOverlap(int64_t a0, int64_t a1, int64_t b0, int64_t b1) { return a0 < b1 && b0 < a1; }

// The pairing of one model: Hungarian on the matchable candidates, then
// leftovers that can join a partner they do not overlap in time.
std::vector<TrackMatch> Pairing(const std::vector<Candidate>& cands, const std::vector<double>& inl,
                                const std::vector<double>& ratio, int na, int nb,
                                const std::vector<NormTrack>& ta, const std::vector<NormTrack>& tb,
                                double min_ratio, double* score) {
  std::vector<double> cost(static_cast<size_t>(na) * nb, kInf);
  std::vector<int> cand_of(static_cast<size_t>(na) * nb, -1);
  for (size_t k = 0; k < cands.size(); ++k) {
    if (ratio[k] < min_ratio) continue;
    cost[static_cast<size_t>(cands[k].ta) * nb + cands[k].tb] = -inl[k];
    cand_of[static_cast<size_t>(cands[k].ta) * nb + cands[k].tb] = static_cast<int>(k);
  }
  const std::vector<int> asg = MinCostAssignment(cost, na, nb);
  std::vector<TrackMatch> out;
  std::vector<std::vector<int>> partners_a(na), partners_b(nb);
  auto add = [&](int k) {
    const Candidate& c = cands[k];
    TrackMatch m;
    m.track_a = c.ta;
    m.track_b = c.tb;
    m.correspondences = static_cast<int64_t>(c.corr.xa.size());
    m.inliers = inl[k];
    m.inlier_ratio = ratio[k];
    out.push_back(m);
    partners_a[c.ta].push_back(c.tb);
    partners_b[c.tb].push_back(c.ta);
  };
  for (int a = 0; a < na; ++a)
    if (asg[a] >= 0) add(cand_of[static_cast<size_t>(a) * nb + asg[a]]);
  // Leftovers, strongest first.
  std::vector<int> order(cands.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int x, int y) { return inl[x] > inl[y]; });
  for (int k : order) {
    if (ratio[k] < min_ratio) continue;
    const Candidate& c = cands[k];
    if (std::find(partners_a[c.ta].begin(), partners_a[c.ta].end(), c.tb) != partners_a[c.ta].end()) continue;
    // The pieces of one person's broken tracks: every partner a track gets
    // must not overlap its other partners in time.
    bool ok = true;
    for (int other : partners_b[c.tb])
      ok = ok && !RangesOverlap(ta[other].first_row, ta[other].end_row, ta[c.ta].first_row, ta[c.ta].end_row);
    for (int other : partners_a[c.ta])
      ok = ok && !RangesOverlap(tb[other].first_row, tb[other].end_row, tb[c.tb].first_row, tb[c.tb].end_row);
    if (ok) add(k);
  }
  *score = 0;
  for (const TrackMatch& m : out) *score += m.inliers;
  return out;
}

// Union-find over (camera, track) nodes with a per-person track list.
struct People {
  std::vector<int> parent;
  std::vector<std::vector<std::pair<int, int>>> members;  // root -> (camera, track)
  int Find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
};

double MedianOf(std::vector<double>* v) {
  if (v->empty()) return kInf;
  const size_t m = v->size() / 2;
  std::nth_element(v->begin(), v->begin() + static_cast<std::ptrdiff_t>(m), v->end());
  return (*v)[m];
}

void Finish(MatchedPerson* p, int64_t rows) {
  p->detections = 0;
  p->cameras = 0;
  p->rows_two_views = 0;
  p->first_row = rows;
  p->end_row = 0;
  std::vector<int> per_row(static_cast<size_t>(rows), 0);
  for (const std::vector<int>& cam : p->track_at) {
    bool any = false;
    for (int64_t r = 0; r < rows; ++r) {
      if (cam[r] < 0) continue;
      any = true;
      ++p->detections;
      ++per_row[r];
      p->first_row = std::min(p->first_row, r);
      p->end_row = std::max(p->end_row, r + 1);
    }
    p->cameras += any ? 1 : 0;
  }
  for (int v : per_row) p->rows_two_views += v >= 2 ? 1 : 0;
  if (p->end_row == 0) p->first_row = 0;
}

}  // namespace

void PeopleMatchingOptions::Check() const {
  TRIPOSE_CHECK(min_overlap_frames >= 1, "people matching: min_overlap_frames must be >= 1");
  TRIPOSE_CHECK(min_correspondences >= 8, "people matching: min_correspondences must be >= 8");
  TRIPOSE_CHECK(max_frames >= 1 && max_hypotheses >= 1 && ransac_iterations >= 1,
                "people matching: max_frames, max_hypotheses and ransac_iterations must be >= 1");
  TRIPOSE_CHECK(std::isfinite(threshold_px) && threshold_px > 0 && std::isfinite(calibrated_threshold_px) &&
                    calibrated_threshold_px > 0,
                "people matching: the thresholds must be positive pixels");
  TRIPOSE_CHECK(min_inlier_ratio > 0 && min_inlier_ratio <= 1, "people matching: min_inlier_ratio must be in (0, 1]");
  TRIPOSE_CHECK(threshold_share >= 0 && calibrated_threshold_share >= 0 && threshold_share < 1 &&
                    calibrated_threshold_share < 1,
                "people matching: the threshold shares must be in [0, 1)");
  TRIPOSE_CHECK(min_relative_ratio >= 0 && min_relative_ratio <= 1,
                "people matching: min_relative_ratio must be in [0, 1]");
  TRIPOSE_CHECK(min_confidence >= 0 && min_confidence < 1, "people matching: min_confidence must be in [0, 1)");
}

std::string PeopleMatchingResult::BriefReport() const {
  std::ostringstream os;
  int multi = 0;
  for (const MatchedPerson& p : people) multi += p.cameras >= 2 ? 1 : 0;
  os << multi << (multi == 1 ? " person" : " people") << " seen by 2+ cameras";
  if (static_cast<int>(people.size()) > multi) os << ", " << people.size() - multi << " by one camera only";
  os << " (" << tracks << " tracks, " << tracks_unmatched << " unmatched; "
     << (calibrated ? "with the rig" : "before calibration") << ")";
  if (calibrated && (per_frame_reassigned || per_frame_detached))
    os << "; frame by frame " << per_frame_reassigned << " detections reassigned, " << per_frame_detached
       << " left out";
  if (!people.empty()) {
    const MatchedPerson& m = people[0];
    os << "; person 0: " << m.cameras << " cameras, rows " << m.first_row << ".." << m.end_row - 1 << ", "
       << m.rows_two_views << " rows in 2+ views";
  }
  return os.str();
}

Json PeopleMatchingResult::ToJson(const std::vector<Camera>& cameras) const {
  Json j;
  j["calibrated"] = calibrated;
  j["tracks"] = tracks;
  j["tracks_unmatched"] = tracks_unmatched;
  j["joins_refused"] = joins_refused;
  j["per_frame_reassigned"] = per_frame_reassigned;
  j["per_frame_detached"] = per_frame_detached;
  j["seconds"] = seconds;
  j["people"] = Json::array();
  for (const MatchedPerson& p : people) {
    Json pj;
    pj["detections"] = p.detections;
    pj["cameras_seen"] = p.cameras;
    pj["rows"] = {p.first_row, p.end_row};
    pj["rows_two_views"] = p.rows_two_views;
    // Per camera: runs [track index, first row, end row).
    Json cams = Json::object();
    for (size_t c = 0; c < p.track_at.size() && c < cameras.size(); ++c) {
      Json runs = Json::array();
      const std::vector<int>& t = p.track_at[c];
      for (size_t r = 0; r < t.size();) {
        if (t[r] < 0) {
          ++r;
          continue;
        }
        size_t e = r;
        while (e < t.size() && t[e] == t[r]) ++e;
        runs.push_back({t[r], static_cast<int64_t>(r), static_cast<int64_t>(e)});
        r = e;
      }
      if (!runs.empty()) cams[cameras[c].name] = runs;
    }
    pj["tracks"] = cams;
    j["people"].push_back(pj);
  }
  j["pairs"] = Json::array();
  for (const CameraPairMatching& pm : pairs) {
    Json m = Json::array();
    for (const TrackMatch& t : pm.matches) m.push_back({t.track_a, t.track_b, t.inlier_ratio});
    j["pairs"].push_back({{"cameras", {cameras[pm.cam_a].name, cameras[pm.cam_b].name}},
                          {"candidates", pm.candidates},
                          {"hypotheses", pm.hypotheses},
                          {"static_candidates", pm.static_candidates},
                          {"matches", m}});
  }
  j["warnings"] = warnings;
  return j;
}

PeopleMatchingResult MatchPeople(const std::vector<Camera>& cameras, const std::vector<std::vector<PersonTrack>>& tracks,
                                 int64_t rows, bool calibrated, const PeopleMatchingOptions& o) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  const int nc = static_cast<int>(cameras.size());
  TRIPOSE_CHECK(static_cast<int>(tracks.size()) == nc, "people matching: one track list per camera");
  PeopleMatchingResult res;
  res.calibrated = calibrated;
  std::vector<std::vector<NormTrack>> norm(nc);
  for (int c = 0; c < nc; ++c)
    for (const PersonTrack& t : tracks[c]) {
      TRIPOSE_CHECK(t.first_row >= 0 && t.end_row() <= rows, "people matching: a track of camera "
                                                                  << cameras[c].name << " leaves the " << rows
                                                                  << " rows");
      norm[c].push_back(Normalise(cameras[c], t, o.min_confidence));
      ++res.tracks;
    }

  // Steps 1-3 per camera pair.
  struct Edge {
    int ca, ta, cb, tb;
    double inliers, ratio;
  };
  std::vector<Edge> edges;
  for (int a = 0; a < nc; ++a)
    for (int b = a + 1; b < nc; ++b) {
      CameraPairMatching pm;
      pm.cam_a = a;
      pm.cam_b = b;
      const double focal = 0.5 * (cameras[a].MeanFocal() + cameras[b].MeanFocal());
      std::vector<Candidate> cands;
      for (int i = 0; i < static_cast<int>(norm[a].size()); ++i)
        for (int k = 0; k < static_cast<int>(norm[b].size()); ++k) {
          if (!RangesOverlap(norm[a][i].first_row, norm[a][i].end_row, norm[b][k].first_row, norm[b][k].end_row))
            continue;
          Candidate c{i, k, Correspondences(norm[a][i], norm[b][k], o.max_frames), 0.0};
          if (c.corr.rows < o.min_overlap_frames || static_cast<int>(c.corr.xa.size()) < o.min_correspondences)
            continue;
          const double size = std::max(norm[a][i].size_px, norm[b][k].size_px);
          c.threshold = calibrated ? std::max(o.calibrated_threshold_px, o.calibrated_threshold_share * size) / focal
                                   : std::max(o.threshold_px, o.threshold_share * size) / focal;
          if (!calibrated) {
            // Before calibration a pairing is only testable when the person
            // moves: someone standing still fits almost any epipolar
            // geometry. With the rig it is (the epipolar lines are known).
            const double spacing = 2.0 * c.threshold;
            c.corr.distinct = DistinctCount(c.corr, spacing);
            if (c.corr.distinct < o.min_distinct) {
              ++pm.static_candidates;
              continue;
            }
          }
          cands.push_back(std::move(c));
        }
      pm.candidates = static_cast<int>(cands.size());
      if (cands.empty()) {
        res.pairs.push_back(pm);
        continue;
      }
      std::vector<Eigen::Matrix3d> models;
      if (calibrated) {
        const Eigen::Matrix3d R = cameras[b].cam_from_world_R * cameras[a].cam_from_world_R.transpose();
        const Eigen::Vector3d t = cameras[b].cam_from_world_t - R * cameras[a].cam_from_world_t;
        models.push_back(EssentialFromPose(R, t.norm() > 0 ? Eigen::Vector3d(t.normalized()) : t));
      } else {
        std::vector<int> order(cands.size());
        std::iota(order.begin(), order.end(), 0);
        std::sort(order.begin(), order.end(),
                  [&](int x, int y) { return cands[x].corr.xa.size() > cands[y].corr.xa.size(); });
        const int nh = std::min<int>(o.max_hypotheses, static_cast<int>(order.size()));
        for (int h = 0; h < nh; ++h) {
          const Corr& c = cands[order[h]].corr;
          RansacOptions ro;
          ro.threshold = cands[order[h]].threshold;
          ro.min_iterations = o.ransac_iterations;
          ro.max_iterations = o.ransac_iterations;
          ro.confidence = 0.999999;
          ro.seed = 17 + static_cast<uint64_t>(h);
          const EssentialRansacResult e = EssentialRansac(c.xa, c.xb, ro, &c.w, /*refine_pose=*/false);
          if (e.stats.success) models.push_back(e.E);
        }
      }
      pm.hypotheses = static_cast<int>(models.size());
      double best = -1;
      std::vector<double> inl(cands.size()), ratio(cands.size());
      for (const Eigen::Matrix3d& E : models) {
        for (size_t k = 0; k < cands.size(); ++k)
          ScoreUnder(E, cands[k].corr, cands[k].threshold, &inl[k], &ratio[k]);
        double score = 0;
        std::vector<TrackMatch> m = Pairing(cands, inl, ratio, static_cast<int>(norm[a].size()),
                                            static_cast<int>(norm[b].size()), norm[a], norm[b], o.min_inlier_ratio,
                                            &score);
        if (score > best) {
          best = score;
          pm.matches = std::move(m);
        }
      }
      for (const TrackMatch& m : pm.matches) edges.push_back({a, m.track_a, b, m.track_b, m.inliers, m.inlier_ratio});
      res.pairs.push_back(std::move(pm));
    }

  // Step 4: people from the matches.
  std::vector<int> base(nc + 1, 0);
  for (int c = 0; c < nc; ++c) base[c + 1] = base[c] + static_cast<int>(norm[c].size());
  People uf;
  uf.parent.resize(base[nc]);
  uf.members.resize(base[nc]);
  for (int c = 0; c < nc; ++c)
    for (int t = 0; t < static_cast<int>(norm[c].size()); ++t) {
      uf.parent[base[c] + t] = base[c] + t;
      uf.members[base[c] + t] = {{c, t}};
    }
  std::stable_sort(edges.begin(), edges.end(), [](const Edge& x, const Edge& y) { return x.inliers > y.inliers; });
  std::vector<std::vector<double>> ratios(base[nc]);  // root -> the inlier shares of its joins
  for (const Edge& e : edges) {
    int ra = uf.Find(base[e.ca] + e.ta), rb = uf.Find(base[e.cb] + e.tb);
    if (ra == rb) continue;
    // A join whose inlier share is far below the person's other joins is
    // another person fitting a model of their own (a camera that sees only
    // someone else): refused.
    std::vector<double> known = ratios[ra];
    known.insert(known.end(), ratios[rb].begin(), ratios[rb].end());
    if (!known.empty() && e.ratio < o.min_relative_ratio * MedianOf(&known)) {
      ++res.joins_refused;
      continue;
    }
    bool conflict = false;
    for (const auto& [c1, t1] : uf.members[ra])
      for (const auto& [c2, t2] : uf.members[rb])
        if (c1 == c2 && RangesOverlap(norm[c1][t1].first_row, norm[c1][t1].end_row, norm[c2][t2].first_row,
                                      norm[c2][t2].end_row))
          conflict = true;
    if (conflict) continue;
    if (uf.members[ra].size() < uf.members[rb].size()) std::swap(ra, rb);
    uf.parent[rb] = ra;
    uf.members[ra].insert(uf.members[ra].end(), uf.members[rb].begin(), uf.members[rb].end());
    uf.members[rb].clear();
    ratios[ra].insert(ratios[ra].end(), ratios[rb].begin(), ratios[rb].end());
    ratios[ra].push_back(e.ratio);
  }
  for (int n = 0; n < base[nc]; ++n) {
    if (uf.Find(n) != n || uf.members[n].empty()) continue;
    MatchedPerson p;
    p.track_at.assign(nc, std::vector<int>(static_cast<size_t>(rows), -1));
    for (const auto& [c, t] : uf.members[n]) {
      const NormTrack& nt = norm[c][t];
      for (int64_t r = nt.first_row; r < nt.end_row; ++r)
        if (nt.Detected(r)) p.track_at[c][r] = t;
    }
    Finish(&p, rows);
    if (p.detections == 0) continue;
    res.people.push_back(std::move(p));
  }

  // Step 5: frame by frame with the rig.
  if (calibrated && o.per_frame && nc >= 3) {
    // E and focal of every ordered camera pair.
    std::vector<Eigen::Matrix3d> E(static_cast<size_t>(nc) * nc);
    std::vector<double> focal(static_cast<size_t>(nc) * nc);
    for (int a = 0; a < nc; ++a)
      for (int b = 0; b < nc; ++b) {
        const Eigen::Matrix3d R = cameras[b].cam_from_world_R * cameras[a].cam_from_world_R.transpose();
        const Eigen::Vector3d t = cameras[b].cam_from_world_t - R * cameras[a].cam_from_world_t;
        E[a * nc + b] = EssentialFromPose(R, t.norm() > 0 ? Eigen::Vector3d(t.normalized()) : t);
        focal[a * nc + b] = 0.5 * (cameras[a].MeanFocal() + cameras[b].MeanFocal());
      }
    // Median over joints of the Sampson distance (px) between two detections.
    auto distance = [&](int a, const NormPoint* pa, int b, const NormPoint* pb) {
      std::vector<double> d;
      for (int j = 0; j < kNumJoints; ++j) {
        if (!(pa[j].w > 0) || !(pb[j].w > 0)) continue;
        const double e2 = SampsonErrorSq(E[a * nc + b], {pa[j].x, pa[j].y}, {pb[j].x, pb[j].y});
        if (std::isfinite(e2)) d.push_back(std::sqrt(e2) * focal[a * nc + b]);
      }
      return d.size() >= 3 ? MedianOf(&d) : kInf;
    };
    const int np = static_cast<int>(res.people.size());
    for (int64_t r = 0; r < rows; ++r) {
      for (int c = 0; c < nc; ++c) {
        // The people that can be judged in this camera: seen in another.
        std::vector<int> judged, judged_refs;
        std::vector<int> fixed_tracks;
        for (int k = 0; k < np; ++k) {
          int refs = 0;
          for (int c2 = 0; c2 < nc; ++c2) refs += (c2 != c && res.people[k].track_at[c2][r] >= 0) ? 1 : 0;
          if (refs >= 2) {
            judged.push_back(k);
            judged_refs.push_back(refs);
          } else if (refs == 1 && res.people[k].track_at[c][r] >= 0) {
            // Seen by one other camera only: a detection that does not fit
            // that camera's is left out (two views that disagree cannot say
            // which is wrong, and a 3D point from them would look right).
            int c2 = 0;
            while (c2 == c || res.people[k].track_at[c2][r] < 0) ++c2;
            const int t = res.people[k].track_at[c][r], t2 = res.people[k].track_at[c2][r];
            const double d = distance(c, norm[c][t].row(r), c2, norm[c2][t2].row(r));
            const double gate = std::max(o.calibrated_threshold_px,
                                         o.calibrated_threshold_share * norm[c][t].row_size[r - norm[c][t].first_row]);
            if (d > gate) {
              res.people[k].track_at[c][r] = -1;
              ++res.per_frame_detached;
            } else {
              fixed_tracks.push_back(t);
            }
          } else if (res.people[k].track_at[c][r] >= 0) {
            fixed_tracks.push_back(res.people[k].track_at[c][r]);
          }
        }
        if (judged.empty()) continue;
        std::vector<int> dets;
        for (int t = 0; t < static_cast<int>(norm[c].size()); ++t)
          if (norm[c][t].Detected(r) && std::find(fixed_tracks.begin(), fixed_tracks.end(), t) == fixed_tracks.end())
            dets.push_back(t);
        const int nj = static_cast<int>(judged.size()), nd = static_cast<int>(dets.size());
        std::vector<double> cost(static_cast<size_t>(nj) * nd, kInf);
        for (int i = 0; i < nj; ++i)
          for (int d = 0; d < nd; ++d) {
            std::vector<double> per_ref;
            const NormPoint* pc = norm[c][dets[d]].row(r);
            for (int c2 = 0; c2 < nc; ++c2) {
              const int t2 = c2 == c ? -1 : res.people[judged[i]].track_at[c2][r];
              if (t2 < 0) continue;
              per_ref.push_back(distance(c, pc, c2, norm[c2][t2].row(r)));
            }
            const double m = MedianOf(&per_ref);
            const double gate =
                std::max(o.calibrated_threshold_px, o.calibrated_threshold_share * norm[c][dets[d]].row_size[r - norm[c][dets[d]].first_row]);
            if (m <= gate) cost[static_cast<size_t>(i) * nd + d] = m;
          }
        const std::vector<int> asg = MinCostAssignment(cost, nj, nd);
        // A person no detection fits keeps theirs (the triangulation's view
        // RANSAC judges it) unless another person took it.
        std::vector<int> taken;
        for (int i = 0; i < nj; ++i)
          if (asg[i] >= 0) taken.push_back(dets[asg[i]]);
        for (int i = 0; i < nj; ++i) {
          int& slot = res.people[judged[i]].track_at[c][r];
          int now = asg[i] >= 0 ? dets[asg[i]] : slot;
          if (asg[i] < 0 && std::find(taken.begin(), taken.end(), slot) != taken.end()) now = -1;
          if (now == slot) continue;
          if (now >= 0) {
            ++res.per_frame_reassigned;
          } else {
            ++res.per_frame_detached;
          }
          slot = now;
        }
      }
    }
    for (MatchedPerson& p : res.people) Finish(&p, rows);
  }

  std::stable_sort(res.people.begin(), res.people.end(), [](const MatchedPerson& x, const MatchedPerson& y) {
    const bool mx = x.cameras >= 2, my = y.cameras >= 2;
    if (mx != my) return mx;
    return x.detections > y.detections;
  });
  // Tracks in no person seen by 2+ cameras.
  std::vector<std::vector<char>> used(nc);
  for (int c = 0; c < nc; ++c) used[c].assign(norm[c].size(), 0);
  for (const MatchedPerson& p : res.people) {
    if (p.cameras < 2) continue;
    for (int c = 0; c < nc; ++c)
      for (int t : p.track_at[c])
        if (t >= 0) used[c][t] = 1;
  }
  std::vector<std::string> lone;  // cameras none of whose tracks is matched
  int64_t tracks_all = 0, cameras_with_tracks = 0;
  for (int c = 0; c < nc; ++c) {
    const int64_t n = std::count(used[c].begin(), used[c].end(), 0);
    res.tracks_unmatched += n;
    tracks_all += static_cast<int64_t>(norm[c].size());
    cameras_with_tracks += norm[c].empty() ? 0 : 1;
    if (!norm[c].empty() && n == static_cast<int64_t>(norm[c].size()))
      lone.push_back("camera " + cameras[c].name + ": none of its " + std::to_string(norm[c].size()) +
                     " tracks matches a person seen by another camera");
  }
  if (cameras_with_tracks >= 2 && static_cast<int64_t>(lone.size()) == cameras_with_tracks) {
    // Nobody matched anywhere: one sentence, not one per camera.
    res.warnings.push_back(
        "no person is matched across the cameras (" + std::to_string(tracks_all) + " tracks in " +
        std::to_string(cameras_with_tracks) + " cameras)" +
        (calibrated ? ": check the calibration and the time offsets"
                    : ": before calibration only motion tells people apart (a person standing still, e.g. a "
                      "static trial, cannot be matched yet), so this sequence gives the calibration nothing; "
                      "triangulate matches them with the calibrated rig"));
  } else {
    for (std::string& w : lone) res.warnings.push_back(std::move(w));
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

std::vector<JointArray> PersonKeypoints(const MatchedPerson& person,
                                        const std::vector<std::vector<PersonTrack>>& tracks, int64_t rows) {
  std::vector<JointArray> out;
  for (size_t c = 0; c < tracks.size(); ++c) {
    JointArray a(rows, kNumJoints, 3, std::numeric_limits<float>::quiet_NaN());
    for (int64_t f = 0; f < rows; ++f)
      for (int j = 0; j < kNumJoints; ++j) a(f, j, 2) = 0.f;
    if (c < person.track_at.size())
      for (int64_t r = 0; r < rows; ++r) {
        const int t = person.track_at[c][r];
        if (t < 0) continue;
        const PersonTrack& pt = tracks[c][t];
        if (r < pt.first_row || r >= pt.end_row()) continue;
        std::copy(pt.kp2d_px.at(r - pt.first_row, 0), pt.kp2d_px.at(r - pt.first_row, 0) + 3 * kNumJoints, a.at(r, 0));
      }
    out.push_back(std::move(a));
  }
  return out;
}

}  // namespace tripose
