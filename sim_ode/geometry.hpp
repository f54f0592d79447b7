// Small geometry helpers in the world frame: quaternion conventions and clearance distances.
// Quaternions are Eigen (w, x, y, z); "sign-fixed" means w >= 0 (q and -q are the same rotation).
#pragma once
#include <algorithm>
#include <cmath>

#include "robot_model.hpp"

namespace ffm {

inline Quat sign_fixed(Quat q) {
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  return q;
}

// Rotation angle between two orientations, rad: theta = 2 acos(|Re(q_a * conj(q_b))|) (paper Eq. 23-24).
inline double orientation_error(const Quat& a, const Quat& b) {
  const double c = std::min(1.0, std::abs(a.normalized().dot(b.normalized())));
  return 2.0 * std::acos(c);
}

// Orientation after rotating at constant world-frame angular velocity w for dt: exact exponential map.
inline Quat integrate_world_rate(const Quat& q, const Vec3& w, double dt) {
  const double angle = w.norm() * dt;
  if (angle < 1e-300) return q;
  return (Quat(Eigen::AngleAxisd(angle, w.normalized())) * q).normalized();
}

inline double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

// Closest distance between segments p1-q1 and p2-q2 (Ericson, Real-Time Collision Detection, 5.1.9).
inline double segment_segment_distance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  const Vec3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kEps = 1e-18;
  double s = 0.0, t = 0.0;
  if (a <= kEps && e <= kEps) return r.norm();
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) { t = 0.0; s = std::clamp(-c / a, 0.0, 1.0); }
      else if (t > 1.0) { t = 1.0; s = std::clamp((b - c) / a, 0.0, 1.0); }
    }
  }
  return ((p1 + d1 * s) - (p2 + d2 * t)).norm();
}

// Distance from a point to an oriented box (centre, rotation world-from-box, half extents); 0 inside.
inline double point_box_distance(const Vec3& p, const Vec3& centre, const Mat3& rot, const Vec3& half) {
  const Vec3 local = rot.transpose() * (p - centre);
  const Vec3 outside = (local.cwiseAbs() - half).cwiseMax(0.0);
  return outside.norm();
}

// Distance from a segment to an oriented box. The point-box distance is convex along the segment,
// so a golden-section search finds the minimum; 60 iterations shrink the interval below 1e-12.
inline double segment_box_distance(const Vec3& a, const Vec3& b, const Vec3& centre, const Mat3& rot, const Vec3& half) {
  auto f = [&](double t) { return point_box_distance(a + t * (b - a), centre, rot, half); };
  constexpr double kInvPhi = 0.6180339887498949;
  double lo = 0.0, hi = 1.0;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int i = 0; i < 60; ++i) {
    if (f1 <= f2) { hi = x2; x2 = x1; f2 = f1; x1 = hi - kInvPhi * (hi - lo); f1 = f(x1); }
    else { lo = x1; x1 = x2; f1 = f2; x2 = lo + kInvPhi * (hi - lo); f2 = f(x2); }
  }
  return std::min({f(0.0), f(1.0), f1, f2});
}

}  // namespace ffm
