// The fits of a pellet to a region of the height map: circles through a flat region's rim (its
// ends), a cylinder on a curved region (its side).
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>

#include <Eigen/Eigenvalues>

#include <binpick/hw/pose.hpp>

#include "height_map.hpp"

namespace binpick::perception::internal {

namespace {

// Gauss-Newton for the centre of a circle of known radius through 2D points.
Eigen::Vector2d FitCircle(const std::vector<Eigen::Vector2d>& p, double r, Eigen::Vector2d c,
                          double* rms) {
  for (int iteration = 0; iteration < 15; ++iteration) {
    Eigen::Matrix2d JtJ = Eigen::Matrix2d::Zero();
    Eigen::Vector2d Jtr = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& q : p) {
      const Eigen::Vector2d d = q - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const Eigen::Vector2d J = -d / dist;  // d(dist - r)/dc
      JtJ += J * J.transpose();
      Jtr += J * (dist - r);
    }
    const Eigen::Vector2d step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    c += step;
    if (step.norm() < 1e-7) break;
  }
  double sum = 0.0;
  for (const Eigen::Vector2d& q : p) sum += std::pow((q - c).norm() - r, 2);
  *rms = p.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(p.size()));
  return c;
}

// Gauss-Newton for the centre and radius of a circle through 2D points.
Eigen::Vector2d FitCircleFreeRadius(const std::vector<Eigen::Vector2d>& p, Eigen::Vector2d c,
                                    double* radius, double* rms) {
  double r = *radius;
  for (int iteration = 0; iteration < 20; ++iteration) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    for (const Eigen::Vector2d& q : p) {
      const Eigen::Vector2d d = q - c;
      const double dist = d.norm();
      if (dist < 1e-9) continue;
      const Eigen::Vector3d J(-d.x() / dist, -d.y() / dist, -1.0);
      JtJ += J * J.transpose();
      Jtr += J * (dist - r);
    }
    const Eigen::Vector3d step = JtJ.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    c += step.head<2>();
    r += step.z();
    if (step.norm() < 1e-8) break;
  }
  double sum = 0.0;
  for (const Eigen::Vector2d& q : p) sum += std::pow((q - c).norm() - r, 2);
  *rms = p.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(p.size()));
  *radius = r;
  return c;
}

// The fraction of the directions round c that the points cover (in 10 deg sectors).
double ArcCoverage(const std::vector<Eigen::Vector2d>& p, const Eigen::Vector2d& c) {
  std::array<bool, 36> seen{};
  for (const Eigen::Vector2d& q : p) {
    const double a = std::atan2(q.y() - c.y(), q.x() - c.x()) + hw::kPi;
    seen[static_cast<std::size_t>(std::min(35.0, a / (2 * hw::kPi) * 36.0))] = true;
  }
  return static_cast<double>(std::count(seen.begin(), seen.end(), true)) / 36.0;
}

// An orthonormal pair spanning the plane normal to a.
std::pair<Eigen::Vector3d, Eigen::Vector3d> Basis(const Eigen::Vector3d& a) {
  const Eigen::Vector3d helper =
      std::abs(a.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d e1 = a.cross(helper).normalized();
  return {e1, a.cross(e1)};
}

// A curved region: a pellet's side.
// Whether the pellet's side ends at its end face where the region stops at `t` along the axis
// (beyond it, the height map drops away or is empty), rather than disappearing under something.
bool EndIsFree(const HeightMap& m, const Region& r, const Eigen::Vector3d& c,
               const Eigen::Vector3d& a, double t, double outward) {
  double top = -1.0;
  for (const Eigen::Vector3d& p : r.points)
    if (std::abs((p - c).dot(a) - t) < 0.8e-3) top = std::max(top, p.z());
  if (top < 0) return false;
  Eigen::Vector3d across = a.cross(Eigen::Vector3d::UnitZ());
  if (across.norm() < 1e-6) return false;
  across.normalize();
  int free = 0;
  int total = 0;
  for (const double beyond : {0.8e-3, 1.6e-3}) {
    for (const double side : {-2e-3, -1e-3, 0.0, 1e-3, 2e-3}) {
      const Eigen::Vector3d q = c + (t + outward * beyond) * a + side * across;
      const int u = static_cast<int>(std::floor((q.x() - m.x0) / m.cell));
      const int v = static_cast<int>(std::floor((q.y() - m.y0) / m.cell));
      if (!m.Inside(u, v)) continue;
      ++total;
      const float z = m.z[m.Index(u, v)];
      free += std::isnan(z) || z < top - 1.5e-3;
    }
  }
  return total > 0 && free >= (total * 7) / 10;
}

}  // namespace

// A flat region: one pellet's end, or several at one height that touch (their tops merge in
// the height map where they meet). The ends are found as circles of the pellet's radius through
// the region's rim (a Hough vote for centres inside the region), one after another, each refined
// by least squares on the rim points near it.
std::vector<Detection> FitEnds(const Region& r, const hw::PelletConfig& pellet, double cell) {
  const double radius = pellet.diameter_m / 2;
  const double half = pellet.length_m / 2;
  const std::size_t n = r.points.size();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : r.points) mean += p;
  mean /= static_cast<double>(n);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : r.points) C += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  if (normal.z() < 0) normal = -normal;
  // Named, not bound: clang 14 cannot capture a structured binding in a lambda.
  const std::pair<Eigen::Vector3d, Eigen::Vector3d> basis = Basis(normal);
  const Eigen::Vector3d& e1 = basis.first;
  const Eigen::Vector3d& e2 = basis.second;
  auto in_plane = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d((p - mean).dot(e1), (p - mean).dot(e2));
  };
  // The region in the plane, on a grid, to tell whether a centre lies on it.
  constexpr double kBin = 0.25e-3;
  Eigen::Vector2d lo(1e9, 1e9);
  Eigen::Vector2d hi(-1e9, -1e9);
  std::vector<Eigen::Vector2d> all;
  all.reserve(n);
  for (const Eigen::Vector3d& p : r.points) {
    all.push_back(in_plane(p));
    lo = lo.cwiseMin(all.back());
    hi = hi.cwiseMax(all.back());
  }
  const int gw = static_cast<int>((hi.x() - lo.x()) / kBin) + 2;
  const int gh = static_cast<int>((hi.y() - lo.y()) / kBin) + 2;
  auto bin = [&](const Eigen::Vector2d& q, int* i, int* j) {
    const double fi = std::floor((q.x() - lo.x()) / kBin);
    const double fj = std::floor((q.y() - lo.y()) / kBin);
    if (!(fi >= 0 && fj >= 0 && fi < gw && fj < gh)) return false;
    *i = static_cast<int>(fi);
    *j = static_cast<int>(fj);
    return true;
  };
  std::vector<std::uint8_t> covered(static_cast<std::size_t>(gw) * static_cast<std::size_t>(gh), 0);
  const int spread = static_cast<int>(std::ceil(0.6 * cell / kBin));
  for (const Eigen::Vector2d& q : all) {
    int i = 0;
    int j = 0;
    if (!bin(q, &i, &j)) continue;
    for (int dj = -spread; dj <= spread; ++dj)
      for (int di = -spread; di <= spread; ++di)
        if (i + di >= 0 && j + dj >= 0 && i + di < gw && j + dj < gh)
          covered[static_cast<std::size_t>(j + dj) * static_cast<std::size_t>(gw) +
                  static_cast<std::size_t>(i + di)] = 1;
  }
  std::vector<Eigen::Vector2d> rim;
  for (const Eigen::Vector3d& p : r.rim) rim.push_back(in_plane(p));

  std::vector<Detection> out;
  auto make = [&](const Eigen::Vector2d& c, double rms) {
    int inside = 0;
    for (const Eigen::Vector2d& q : all) inside += (q - c).norm() <= radius;
    const double coverage =
        inside * cell * cell / std::max(0.2, normal.z()) / (hw::kPi * radius * radius);
    Detection d;
    const Eigen::Vector3d face = mean + c.x() * e1 + c.y() * e2;
    d.axis_Base = normal;
    d.centre_Base = face - half * normal;
    d.grasp_Base = face;
    d.approach_Base = normal;
    d.seen = SurfaceKind::kEnd;
    d.fit_rms_m = rms;
    d.coverage = std::min(1.0, coverage);
    d.cells = inside;
    d.top_m = r.top;
    return d;
  };
  const double area = static_cast<double>(n) * cell * cell / std::max(0.2, normal.z());
  const double disc = hw::kPi * radius * radius;
  const int full_rim = static_cast<int>(2 * hw::kPi * radius / cell);
  std::vector<bool> used(rim.size(), false);
  for (int found = 0; found < 6; ++found) {
    // Votes: every unused rim point for the centres one radius away that lie on the region.
    std::vector<float> votes(covered.size(), 0.0f);
    constexpr int kAngles = 96;
    for (std::size_t k = 0; k < rim.size(); ++k) {
      if (used[k]) continue;
      for (int a = 0; a < kAngles; ++a) {
        const double t = 2 * hw::kPi * a / kAngles;
        int i = 0;
        int j = 0;
        if (!bin(rim[k] + radius * Eigen::Vector2d(std::cos(t), std::sin(t)), &i, &j)) continue;
        const std::size_t at = static_cast<std::size_t>(j) * static_cast<std::size_t>(gw) +
                               static_cast<std::size_t>(i);
        if (covered[at]) votes[at] += 1.0f;
      }
    }
    // The best centre, its votes summed over its neighbours (a centre falls between bins).
    float best = 0.0f;
    Eigen::Vector2d centre = Eigen::Vector2d::Zero();
    for (int j = 1; j + 1 < gh; ++j) {
      for (int i = 1; i + 1 < gw; ++i) {
        float sum = 0.0f;
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di)
            sum += votes[static_cast<std::size_t>(j + dj) * static_cast<std::size_t>(gw) +
                         static_cast<std::size_t>(i + di)];
        if (sum > best) {
          best = sum;
          centre = lo + Eigen::Vector2d((i + 0.5) * kBin, (j + 0.5) * kBin);
        }
      }
    }
    // Each rim point votes once per angle bin it reaches: a rim seen all round gives about
    // full_rim x (3 bins) votes near the true centre. A quarter of a rim is enough.
    if (best < 0.25f * static_cast<float>(full_rim)) break;
    std::vector<Eigen::Vector2d> near;
    std::vector<std::size_t> near_index;
    for (std::size_t k = 0; k < rim.size(); ++k) {
      if (!used[k] && std::abs((rim[k] - centre).norm() - radius) < 1.0e-3) {
        near.push_back(rim[k]);
        near_index.push_back(k);
      }
    }
    if (near.size() < 8) break;
    double rms = 0.0;
    Eigen::Vector2d c = FitCircle(near, radius, centre, &rms);
    // With the rim seen nearly all round, its own radius is free: the rim cells lie a fraction
    // of a cell inside the true edge, which would bias a fixed-radius fit of a partial rim.
    if (ArcCoverage(near, c) > 0.75) {
      double free_radius = radius;
      double free_rms = 0.0;
      const Eigen::Vector2d free_c = FitCircleFreeRadius(near, c, &free_radius, &free_rms);
      if (std::abs(free_radius - radius) < 0.6e-3 && (free_c - c).norm() < 1e-3) {
        c = free_c;
        rms = free_rms;
      }
    }
    for (const std::size_t k : near_index) used[k] = true;
    if (rms > 0.4e-3) continue;
    out.push_back(make(c, rms));
  }
  // No rim to speak of (hidden all round), but the region is an end's size: its centroid.
  if (out.empty() && area > 0.7 * disc && area < 1.3 * disc) out.push_back(make({0, 0}, 0.3e-3));
  return out;
}

std::vector<Detection> FitSide(const HeightMap& m, const Region& r, const hw::PelletConfig& pellet,
                               const Eigen::Vector3d& axis_guess, bool split) {
  const double radius = pellet.diameter_m / 2;
  const std::size_t n = r.points.size();
  Eigen::Vector3d a = axis_guess.normalized();
  // Surface points one radius in along their normals lie on the axis.
  Eigen::Vector3d on_axis = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) on_axis += r.points[i] - radius * r.normals[i];
  on_axis /= static_cast<double>(n);
  double rms = 0.0;
  Eigen::Vector3d c = on_axis;
  for (int round = 0; round < 2; ++round) {
    const auto [e1, e2] = Basis(a);
    std::vector<Eigen::Vector2d> q;
    q.reserve(n);
    for (const Eigen::Vector3d& p : r.points) q.emplace_back((p - c).dot(e1), (p - c).dot(e2));
    const Eigen::Vector2d c2 = FitCircle(q, radius, Eigen::Vector2d::Zero(), &rms);
    c = c + c2.x() * e1 + c2.y() * e2;
    // The axis again, from the points moved onto the axis line through c.
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    std::vector<Eigen::Vector3d> axis_points;
    for (const Eigen::Vector3d& p : r.points) {
      const Eigen::Vector3d d = p - c;
      const Eigen::Vector3d radial = d - d.dot(a) * a;
      if (radial.norm() < 1e-9) continue;
      axis_points.push_back(p - radius * radial.normalized());
    }
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : axis_points) mean += p;
    mean /= static_cast<double>(std::max<std::size_t>(1, axis_points.size()));
    for (const Eigen::Vector3d& p : axis_points) C += (p - mean) * (p - mean).transpose();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
    const Eigen::Vector3d refined = eig.eigenvectors().col(2);
    // Only where the points spread along the axis enough to say so.
    if (eig.eigenvalues()(2) > 4.0 * std::max(eig.eigenvalues()(1), 1e-12) &&
        std::abs(refined.dot(a)) > std::cos(hw::DegToRad(10.0))) {
      a = refined.dot(a) > 0 ? refined : -refined;
    }
    c = mean;
  }
  if (a.z() < 0 || (std::abs(a.z()) < 1e-9 && a.x() < 0)) a = -a;
  double t_min = 1e9;
  double t_max = -1e9;
  double ang_min = 1e9;
  double ang_max = -1e9;
  const auto [e1, e2] = Basis(a);
  for (const Eigen::Vector3d& p : r.points) {
    const double t = (p - c).dot(a);
    t_min = std::min(t_min, t);
    t_max = std::max(t_max, t);
    const double ang = std::atan2((p - c).dot(e2), (p - c).dot(e1));
    ang_min = std::min(ang_min, ang);
    ang_max = std::max(ang_max, ang);
  }
  const double seen_length = t_max - t_min;
  // Pellets lying end to end make one side region: as many as its length holds. Each part is
  // fitted on its own, so that pellets beside each other's axis or turned against it are found
  // too; when a part does not fit, the whole is placed as a row on one axis below.
  const int parts = std::clamp(static_cast<int>(std::lround(seen_length / pellet.length_m)), 1, 3);
  if (split && parts > 1 && seen_length > pellet.length_m + 2e-3) {
    // The parts along the axis between cuts; each cut is moved (by up to 2 mm from an equal
    // division) to where the parts fit best: the junction of two pellets.
    const double each = seen_length / parts;
    const auto fit_part = [&](double from, double to) {
      Region part;
      for (std::size_t i = 0; i < n; ++i) {
        const double t = (r.points[i] - c).dot(a) - t_min;
        if (t < from || t >= to) continue;
        part.points.push_back(r.points[i]);
        part.normals.push_back(r.normals[i]);
        part.top = std::max(part.top, r.points[i].z());
      }
      if (part.points.size() < 20) return std::vector<Detection>{};
      // The part's own axis: the direction its normals are all square to.
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      for (const Eigen::Vector3d& nrm : part.normals) S += nrm * nrm.transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> normals(S);
      return FitSide(m, part, pellet, normals.eigenvectors().col(0), false);
    };
    std::vector<Detection> row;
    double from = 0.0;
    for (int k = 0; k < parts && static_cast<int>(row.size()) == k; ++k) {
      if (k == parts - 1) {
        const std::vector<Detection> last = fit_part(from, seen_length + 1e-9);
        if (last.size() == 1) row.push_back(last[0]);
        break;
      }
      double best_rms = 1e9;
      double best_cut = 0.0;
      std::optional<Detection> best;
      for (double shift = -2e-3; shift <= 2e-3 + 1e-9; shift += 0.5e-3) {
        const double cut = (k + 1) * each + shift;
        const std::vector<Detection> one = fit_part(from, cut);
        if (one.size() == 1 && one[0].fit_rms_m < best_rms) {
          best_rms = one[0].fit_rms_m;
          best_cut = cut;
          best = one[0];
        }
      }
      if (!best) break;
      row.push_back(*best);
      from = best_cut;
    }
    if (static_cast<int>(row.size()) == parts) return row;
  }
  if (rms > 0.5e-3) return {};
  const int count = seen_length > pellet.length_m + 2e-3
                        ? static_cast<int>(std::lround(seen_length / pellet.length_m))
                        : 1;
  if (count > 3 || (count > 1 && std::abs(seen_length - count * pellet.length_m) > 2e-3)) return {};
  if (count > 1) {
    std::vector<Detection> row;
    Eigen::Vector3d up = Eigen::Vector3d::UnitZ() - a.z() * a;
    up = up.norm() > 1e-6 ? up.normalized() : e1;
    const double each = seen_length / count;
    for (int k = 0; k < count; ++k) {
      Detection d;
      d.axis_Base = a;
      d.centre_Base = c + (t_min + (k + 0.5) * each) * a;
      d.grasp_Base = d.centre_Base + radius * up;
      d.approach_Base = up;
      d.seen = SurfaceKind::kSide;
      d.fit_rms_m = rms;
      d.coverage = std::clamp(each / pellet.length_m, 0.0, 1.0);
      d.cells = static_cast<int>(n) / count;
      d.top_m = r.top;
      row.push_back(d);
    }
    return row;
  }
  Detection d;
  d.axis_Base = a;
  // Along the axis: from an end that is seen to end there, when only one is; else the middle.
  const bool low_free = EndIsFree(m, r, c, a, t_min, -1.0);
  const bool high_free = EndIsFree(m, r, c, a, t_max, +1.0);
  double t_centre = 0.5 * (t_min + t_max);
  if (high_free && !low_free) t_centre = t_max - 0.5 * pellet.length_m;
  if (low_free && !high_free) t_centre = t_min + 0.5 * pellet.length_m;
  d.centre_Base = c + t_centre * a;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ() - a.z() * a;
  up = up.norm() > 1e-6 ? up.normalized() : e1;
  d.grasp_Base = d.centre_Base + radius * up;
  d.approach_Base = up;
  d.seen = SurfaceKind::kSide;
  d.fit_rms_m = rms;
  d.coverage = std::clamp(seen_length / pellet.length_m, 0.0, 1.0);
  d.cells = static_cast<int>(n);
  d.top_m = r.top;
  return {d};
}

}  // namespace binpick::perception::internal
