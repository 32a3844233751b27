#include "tripose/geometry/epipolar_batch.h"

#include <cmath>
#include <limits>

#include "tripose/core/cpu_dispatch.h"
#include "tripose/geometry/epipolar.h"

// Compiled with -fno-math-errno (geometry/CMakeLists.txt), so that the
// per-lane square roots below become one vector instruction.

namespace tripose::epipolar_internal {

namespace {

constexpr int L = kBatchLanes;
typedef double V __attribute__((vector_size(8 * L)));
typedef long long M __attribute__((vector_size(8 * L)));

#define TRIPOSE_LANE_INLINE inline __attribute__((always_inline))

TRIPOSE_LANE_INLINE V Splat(double x) { return V{} + x; }
TRIPOSE_LANE_INLINE V Abs(V x) { return (V)((M)x & 0x7fffffffffffffffLL); }
TRIPOSE_LANE_INLINE V Sqrt(V x) {
  V r;
  for (int l = 0; l < L; ++l) r[l] = std::sqrt(x[l]);
  return r;
}
TRIPOSE_LANE_INLINE V Max(V a, V b) { return a > b ? a : b; }
TRIPOSE_LANE_INLINE V Min(V a, V b) { return a < b ? a : b; }
TRIPOSE_LANE_INLINE M Finite(V x) { return (x - x) == 0.0; }  // NaN and +-inf give NaN
// sum_{j = k..7} a[j] b[j] with three partial sums (shorter dependency chains).
TRIPOSE_LANE_INLINE V Dot8From(const V* a, const V* b, int k) {
  V s0 = V{}, s1 = V{}, s2 = V{};
#pragma GCC unroll 16
  for (int j = k; j < 8; j += 3) {
    s0 += a[j] * b[j];
    if (j + 1 < 8) s1 += a[j + 1] * b[j + 1];
    if (j + 2 < 8) s2 += a[j + 2] * b[j + 2];
  }
  return (s0 + s1) + s2;
}
TRIPOSE_LANE_INLINE bool Any(M m) {
  long long a = 0;
  for (int l = 0; l < L; ++l) a |= m[l];
  return a != 0;
}

constexpr double kSqrt2 = 1.4142135623730951;

// The whole batch: every step below is the scalar minimal path of
// EpipolarEstimator<8>::GenerateModels and MsacSampsonScore done in L lanes.
TRIPOSE_HOT_KERNEL void Kernel(const BatchData& d, const int* samples, int count, double th2, double* F_out,
                               double* score_out, int* inliers_out, char* ok_out) {
  // Lanes past `count` repeat the last sample (finite numbers, ignored).
  int idx[L][8];
  M valid;
  #pragma GCC unroll 16
  for (int l = 0; l < L; ++l) {
    const int* s = samples + 8 * (l < count ? l : count - 1);
    bool good = l < count;
    #pragma GCC unroll 16
    for (int k = 0; k < 8; ++k) {
      idx[l][k] = s[k];
      good = good && d.row_ok[s[k]];
    }
    valid[l] = good ? -1 : 0;
  }

  // 1. The null vector f of the 8x9 rows. Every row ends in 1 (unweighted
  // samples), so row 0 eliminates that column exactly (a pivot as large as
  // any other in it): the differences D = rows 1..7 - row 0 (7x8) give
  // f[0..7] as their null vector and row 0 gives f[8] = -row0[0..7] . f[0..7].
  // D's null vector by Householder reflections from the right,
  // D H_0 ... H_6 = [L 0] (lower triangular), so it is H_0 ... H_6 e_7.
  V A[7][8], r0[8];
  #pragma GCC unroll 16
  for (int j = 0; j < 8; ++j)
    #pragma GCC unroll 16
    for (int l = 0; l < L; ++l) r0[j][l] = d.rows[static_cast<size_t>(idx[l][0]) * 9 + j];
  #pragma GCC unroll 16
  for (int k = 0; k < 7; ++k) {
    #pragma GCC unroll 16
    for (int j = 0; j < 8; ++j)
      #pragma GCC unroll 16
      for (int l = 0; l < L; ++l) A[k][j][l] = d.rows[static_cast<size_t>(idx[l][k + 1]) * 9 + j];
    #pragma GCC unroll 16
    for (int j = 0; j < 8; ++j) A[k][j] -= r0[j];
  }
  V beta[7];
  V dmax = Splat(0.0), dmin = Splat(std::numeric_limits<double>::infinity());
  #pragma GCC unroll 16
  for (int k = 0; k < 7; ++k) {
    const V nrm2 = Dot8From(A[k], A[k], k);
    const V nrm = Sqrt(nrm2);
    const V a0 = A[k][k];
    const V alpha = a0 >= 0.0 ? -nrm : nrm;
    A[k][k] = a0 - alpha;  // row k now holds the reflector's vector v (columns k..7)
    beta[k] = 2.0 / (2.0 * nrm2 - 2.0 * a0 * alpha);  // 2 / |v|^2
    #pragma GCC unroll 16
    for (int i = k + 1; i < 7; ++i) {
      const V f = beta[k] * Dot8From(A[i], A[k], k);
      #pragma GCC unroll 16
      for (int j = k; j < 8; ++j) A[i][j] -= f * A[k][j];
    }
    const V ad = Abs(alpha);
    dmax = Max(dmax, ad);
    dmin = Min(dmin, ad);
  }
  M ok = valid & (dmin > 1e-10 * dmax);
  V y[9];
  #pragma GCC unroll 16
  for (int j = 0; j < 7; ++j) y[j] = Splat(0.0);
  y[7] = Splat(1.0);
  #pragma GCC unroll 16
  for (int k = 6; k >= 0; --k) {
    const V f = beta[k] * Dot8From(A[k], y, k);
    #pragma GCC unroll 16
    for (int j = k; j < 8; ++j) y[j] -= f * A[k][j];
  }
  y[8] = -Dot8From(r0, y, 0);

  // 2. Each sample's own Hartley frame (centroid, mean distance sqrt 2).
  V p1x[8], p1y[8], p2x[8], p2y[8];
  #pragma GCC unroll 16
  for (int k = 0; k < 8; ++k)
    #pragma GCC unroll 16
    for (int l = 0; l < L; ++l) {
      const int i = idx[l][k];
      p1x[k][l] = d.x1[i].x();
      p1y[k][l] = d.x1[i].y();
      p2x[k][l] = d.x2[i].x();
      p2y[k][l] = d.x2[i].y();
    }
  V c1x = Splat(0.0), c1y = Splat(0.0), c2x = Splat(0.0), c2y = Splat(0.0);
  #pragma GCC unroll 16
  for (int k = 0; k < 8; ++k) {
    c1x += p1x[k];
    c1y += p1y[k];
    c2x += p2x[k];
    c2y += p2y[k];
  }
  c1x /= 8.0;
  c1y /= 8.0;
  c2x /= 8.0;
  c2y /= 8.0;
  V d1 = Splat(0.0), d2 = Splat(0.0);
  #pragma GCC unroll 16
  for (int k = 0; k < 8; ++k) {
    const V ax = p1x[k] - c1x, ay = p1y[k] - c1y, bx = p2x[k] - c2x, by = p2y[k] - c2y;
    d1 += Sqrt(ax * ax + ay * ay);
    d2 += Sqrt(bx * bx + by * by);
  }
  d1 /= 8.0;
  d2 /= 8.0;
  const V scale_ref = 1e-12 * (1.0 + Sqrt(c1x * c1x + c1y * c1y) + Sqrt(c2x * c2x + c2y * c2y));
  ok &= (d1 > scale_ref) & (d2 > scale_ref);
  const V s1 = kSqrt2 / d1, s2 = kSqrt2 / d2;

  // 3. G = (T2 S2^-1)^T Fn (T1 S1^-1): the set frame's F in the sample's frame.
  // T S^-1 = [p 0 qx; 0 p qy; 0 0 1], p = s_set / s, q = s_set (c - c_set).
  const V p1 = d.set_s1 / s1, q1x = d.set_s1 * (c1x - d.set_c1.x()), q1y = d.set_s1 * (c1y - d.set_c1.y());
  const V p2 = d.set_s2 / s2, q2x = d.set_s2 * (c2x - d.set_c2.x()), q2y = d.set_s2 * (c2y - d.set_c2.y());
  V G[3][3];
  {
    V H[3][3];
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r) {
      const V f0 = y[3 * r], f1 = y[3 * r + 1], f2 = y[3 * r + 2];
      H[r][0] = p1 * f0;
      H[r][1] = p1 * f1;
      H[r][2] = q1x * f0 + q1y * f1 + f2;
    }
    #pragma GCC unroll 16
    for (int c = 0; c < 3; ++c) {
      G[0][c] = p2 * H[0][c];
      G[1][c] = p2 * H[1][c];
      G[2][c] = q2x * H[0][c] + q2y * H[1][c] + H[2][c];
    }
    V gmax = Splat(0.0);
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r)
      #pragma GCC unroll 16
      for (int c = 0; c < 3; ++c) gmax = Max(gmax, Abs(G[r][c]));
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r)
      #pragma GCC unroll 16
      for (int c = 0; c < 3; ++c) G[r][c] /= gmax;
  }

  // 4. Rank 2 (ProjectToRank2, whose input here has a unit largest entry):
  // the smallest eigenvalue of M = G^T G by Newton on its characteristic
  // cubic from 0, the eigenvector from the largest cross product of two rows
  // of M - l I, and G (I - v v^T). Lanes where that fails take the scalar
  // function itself (its SVD fallback).
  V P[3][3];
  M fallback;
  {
    V Mm[3][3];
    #pragma GCC unroll 16
    for (int a = 0; a < 3; ++a)
      #pragma GCC unroll 16
      for (int b = a; b < 3; ++b) {
        Mm[a][b] = G[0][a] * G[0][b] + G[1][a] * G[1][b] + G[2][a] * G[2][b];
        Mm[b][a] = Mm[a][b];
      }
    const V c2 = Mm[0][0] + Mm[1][1] + Mm[2][2];
    const V c1 = Mm[0][0] * Mm[1][1] - Mm[0][1] * Mm[0][1] + Mm[0][0] * Mm[2][2] - Mm[0][2] * Mm[0][2] +
                 Mm[1][1] * Mm[2][2] - Mm[1][2] * Mm[1][2];
    const V det = G[0][0] * (G[1][1] * G[2][2] - G[1][2] * G[2][1]) -
                  G[0][1] * (G[1][0] * G[2][2] - G[1][2] * G[2][0]) +
                  G[0][2] * (G[1][0] * G[2][1] - G[1][1] * G[2][0]);
    const V c0 = det * det;
    V lam = Splat(0.0);
    M active = ok, converged = M{} & 0;
    for (int it = 0; it < 40 && Any(active); ++it) {
      const V q = ((lam - c2) * lam + c1) * lam - c0;
      const V dq = (3.0 * lam - 2.0 * c2) * lam + c1;
      const M go = active & (dq > 0.0);
      const V step = -q / dq;
      const M forward = step >= 0.0;
      converged |= go & ~forward;  // rounding past the root
      const M move = go & forward;
      lam = move ? lam + step : lam;
      const M settled = move & (step <= 1e-15 * c2 + 1e-300);
      converged |= settled;
      active = move & ~settled;
    }
    V N[3][3];
    #pragma GCC unroll 16
    for (int a = 0; a < 3; ++a)
      #pragma GCC unroll 16
      for (int b = 0; b < 3; ++b) N[a][b] = a == b ? Mm[a][b] - lam : Mm[a][b];
    auto cross = [](const V* u, const V* w, V* out) {
      out[0] = u[1] * w[2] - u[2] * w[1];
      out[1] = u[2] * w[0] - u[0] * w[2];
      out[2] = u[0] * w[1] - u[1] * w[0];
    };
    V ca[3], cb[3], cc[3];
    cross(N[0], N[1], ca);
    cross(N[0], N[2], cb);
    cross(N[1], N[2], cc);
    const V na = ca[0] * ca[0] + ca[1] * ca[1] + ca[2] * ca[2];
    const V nb = cb[0] * cb[0] + cb[1] * cb[1] + cb[2] * cb[2];
    const V nc = cc[0] * cc[0] + cc[1] * cc[1] + cc[2] * cc[2];
    const M a_ge_b = na >= nb, a_ge_c = na >= nc, b_ge_c = nb >= nc;
    V v[3];
    #pragma GCC unroll 16
    for (int e = 0; e < 3; ++e) v[e] = a_ge_b ? (a_ge_c ? ca[e] : cc[e]) : (b_ge_c ? cb[e] : cc[e]);
    const V nbest = Max(na, Max(nb, nc));
    const V c22 = c2 * c2;
    const M good = converged & (nbest > 1e-12 * c22 * c22) & Finite(nbest);
    const V inv = 1.0 / Sqrt(nbest);
    #pragma GCC unroll 16
    for (int e = 0; e < 3; ++e) v[e] *= inv;
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r) {
      const V gv = G[r][0] * v[0] + G[r][1] * v[1] + G[r][2] * v[2];
      #pragma GCC unroll 16
      for (int c = 0; c < 3; ++c) P[r][c] = G[r][c] - gv * v[c];
    }
    fallback = ok & ~good;
  }
  if (Any(fallback))
    #pragma GCC unroll 16
    for (int l = 0; l < L; ++l) {
      if (!fallback[l]) continue;
      Eigen::Matrix3d Gl;
      #pragma GCC unroll 16
      for (int r = 0; r < 3; ++r)
        #pragma GCC unroll 16
        for (int c = 0; c < 3; ++c) Gl(r, c) = G[r][c][l];
      const Eigen::Matrix3d Pl = ProjectToRank2(Gl);
      #pragma GCC unroll 16
      for (int r = 0; r < 3; ++r)
        #pragma GCC unroll 16
        for (int c = 0; c < 3; ++c) P[r][c][l] = Pl(r, c);
    }

  // 5. Back to the input coordinates: F = S2^T P S1, unit Frobenius norm.
  V F[3][3];
  {
    V H[3][3];
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r) {
      H[r][0] = s1 * P[r][0];
      H[r][1] = s1 * P[r][1];
      H[r][2] = P[r][2] - s1 * c1x * P[r][0] - s1 * c1y * P[r][1];
    }
    #pragma GCC unroll 16
    for (int c = 0; c < 3; ++c) {
      F[0][c] = s2 * H[0][c];
      F[1][c] = s2 * H[1][c];
      F[2][c] = H[2][c] - s2 * c2x * H[0][c] - s2 * c2y * H[1][c];
    }
    V n2 = Splat(0.0);
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r)
      #pragma GCC unroll 16
      for (int c = 0; c < 3; ++c) n2 += F[r][c] * F[r][c];
    const V nrm = Sqrt(n2);
    ok &= (nrm > 0.0) & Finite(nrm);
    M fin = ok;
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r)
      #pragma GCC unroll 16
      for (int c = 0; c < 3; ++c) {
        F[r][c] /= nrm;
        fin &= Finite(F[r][c]);
      }
    ok = fin;
  }

  // 6. MSAC score of the squared Sampson distance (MsacSampsonScore).
  V total = Splat(0.0);
  M inl = M{} & 0;
  for (int i = 0; i < d.n; ++i) {
    const double u1 = d.x1[i].x(), v1 = d.x1[i].y(), u2 = d.x2[i].x(), v2 = d.x2[i].y();
    const V l0 = F[0][0] * u1 + F[0][1] * v1 + F[0][2];
    const V l1 = F[1][0] * u1 + F[1][1] * v1 + F[1][2];
    const V l2 = F[2][0] * u1 + F[2][1] * v1 + F[2][2];
    const V m0 = F[0][0] * u2 + F[1][0] * v2 + F[2][0];
    const V m1 = F[0][1] * u2 + F[1][1] * v2 + F[2][1];
    const V e = u2 * l0 + v2 * l1 + l2;
    const V num = e * e;
    const V den = l0 * l0 + l1 * l1 + m0 * m0 + m1 * m1;
    const double wi = d.w ? d.w[i] : 1.0;
    const M dpos = den > 0.0;
    const M in = (dpos & (num <= th2 * den)) | (~dpos & (num == 0.0));
    const V cost = dpos ? wi * (num / den) : Splat(0.0);
    total += in ? cost : Splat(wi * th2);
    inl -= in;  // a true lane is -1
  }

  for (int l = 0; l < count; ++l) {
    ok_out[l] = ok[l] ? 1 : 0;
    score_out[l] = total[l];
    inliers_out[l] = static_cast<int>(inl[l]);
    #pragma GCC unroll 16
    for (int r = 0; r < 3; ++r)
      #pragma GCC unroll 16
      for (int c = 0; c < 3; ++c) F_out[9 * l + 3 * r + c] = F[r][c][l];
  }
}

}  // namespace

void EightPointBatch(const BatchData& data, const int* samples, int count, double th2, Eigen::Matrix3d* F,
                     double* score, int* inliers, char* ok) {
  if (count <= 0) return;
  if (count > L) count = L;
  double f[9 * L];
  Kernel(data, samples, count, th2, f, score, inliers, ok);
  for (int l = 0; l < count; ++l)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) F[l](r, c) = f[9 * l + 3 * r + c];
}

}  // namespace tripose::epipolar_internal
