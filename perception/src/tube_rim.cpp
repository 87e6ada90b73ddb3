#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include <Eigen/Dense>

#include <binpick/perception/tube_rim.hpp>

namespace binpick::perception {

namespace {

constexpr double kPi = 3.14159265358979323846;

// The circle through 2D points (Kasa's algebraic fit: x^2 + y^2 + D x + E y + F = 0).
bool FitCircle(const std::vector<Eigen::Vector2d>& p, Eigen::Vector2d* centre, double* radius) {
  if (p.size() < 3) return false;
  Eigen::MatrixXd A(static_cast<Eigen::Index>(p.size()), 3);
  Eigen::VectorXd b(static_cast<Eigen::Index>(p.size()));
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto r = static_cast<Eigen::Index>(i);
    A(r, 0) = p[i].x();
    A(r, 1) = p[i].y();
    A(r, 2) = 1.0;
    b(r) = -(p[i].squaredNorm());
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  *centre = Eigen::Vector2d(-s[0] / 2, -s[1] / 2);
  const double r2 = centre->squaredNorm() - s[2];
  if (!(r2 > 0) || !std::isfinite(r2)) return false;
  *radius = std::sqrt(r2);
  return true;
}

std::string Mm(double m) {
  char t[32];
  std::snprintf(t, sizeof t, "%.2f mm", m * 1e3);
  return t;
}

}  // namespace

TubeRim FitTubeRim(const Cloud& cloud, const Eigen::Vector3d& near, double bore_radius_m,
                   double search_m, const TubeRimOptions& o) {
  TubeRim out;
  out.rays = o.rays;
  const double reach = search_m + bore_radius_m + 0.004;  // the rim is a 3 mm wall
  // The points round the mouth, horizontally.
  std::vector<Eigen::Vector3d> near_points;
  for (const Eigen::Vector3f& pf : cloud.points_m) {
    const Eigen::Vector3d p = pf.cast<double>();
    if ((p.head<2>() - near.head<2>()).norm() <= reach && std::abs(p.z() - near.z()) < 0.03)
      near_points.push_back(p);
  }
  if (near_points.size() < 100) {
    out.why_not = "the sweep has " + std::to_string(near_points.size()) +
                  " points round the mouth (100 at least)";
    return out;
  }
  // The rim's top: the commonest height (0.2 mm bins) of what lies within the search, above
  // anything seen down the bore.
  std::map<long, int> bins;
  for (const Eigen::Vector3d& p : near_points) ++bins[std::lround(p.z() / 0.0002)];
  long best_bin = 0;
  int best_count = 0;
  for (const auto& [bin, count] : bins) {
    if (count > best_count) {
      best_count = count;
      best_bin = bin;
    }
  }
  double rim_z = 0.0;
  {
    double sum = 0.0;
    int n = 0;
    for (const Eigen::Vector3d& p : near_points) {
      if (std::abs(p.z() - static_cast<double>(best_bin) * 0.0002) < o.rim_band_m) {
        sum += p.z();
        ++n;
      }
    }
    rim_z = sum / std::max(1, n);
  }
  std::vector<Eigen::Vector2d> top;
  for (const Eigen::Vector3d& p : near_points)
    if (std::abs(p.z() - rim_z) < o.rim_band_m) top.push_back(p.head<2>());

  // Along each ray from a centre, the innermost point of the rim's top beyond a quarter of the
  // bore: the edge. Twice: from the camera's centre, then from the first fit's.
  Eigen::Vector2d centre = near.head<2>();
  double radius = bore_radius_m;
  std::vector<Eigen::Vector2d> edge;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<double> nearest(static_cast<std::size_t>(o.rays), 1e9);
    std::vector<Eigen::Vector2d> at(static_cast<std::size_t>(o.rays));
    const double half_width = kPi / o.rays;  // each ray's sector
    for (const Eigen::Vector2d& q : top) {
      const Eigen::Vector2d v = q - centre;
      const double r = v.norm();
      if (r < 0.25 * bore_radius_m || r > bore_radius_m + 0.003 + (pass == 0 ? search_m : 0.001))
        continue;
      double a = std::atan2(v.y(), v.x());
      if (a < 0) a += 2 * kPi;
      const int k = std::min(o.rays - 1, static_cast<int>(a / (2 * half_width)));
      if (r < nearest[static_cast<std::size_t>(k)]) {
        nearest[static_cast<std::size_t>(k)] = r;
        at[static_cast<std::size_t>(k)] = q;
      }
    }
    edge.clear();
    for (int k = 0; k < o.rays; ++k)
      if (nearest[static_cast<std::size_t>(k)] < 1e8)
        edge.push_back(at[static_cast<std::size_t>(k)]);
    if (!FitCircle(edge, &centre, &radius)) {
      out.why_not = "no circle through the rim's edge (" + std::to_string(edge.size()) + " points)";
      return out;
    }
    // Outliers (a pellet's shadow, a glint) out before the second pass.
    std::vector<double> residual;
    for (const Eigen::Vector2d& q : edge)
      residual.push_back(std::abs((q - centre).norm() - radius));
    std::vector<double> sorted = residual;
    std::sort(sorted.begin(), sorted.end());
    const double limit = std::max(3 * sorted[sorted.size() / 2], 0.0001);
    std::vector<Eigen::Vector2d> kept;
    for (std::size_t i = 0; i < edge.size(); ++i)
      if (residual[i] <= limit) kept.push_back(edge[i]);
    if (!FitCircle(kept, &centre, &radius)) {
      out.why_not = "no circle through the rim's edge once outliers are out";
      return out;
    }
    edge = kept;
  }
  double ss = 0.0;
  for (const Eigen::Vector2d& q : edge) ss += std::pow((q - centre).norm() - radius, 2);
  out.fit_rms_m = std::sqrt(ss / static_cast<double>(edge.size()));
  out.edge_points = static_cast<int>(edge.size());
  out.radius_m = radius;
  out.centre_Base = Eigen::Vector3d(centre.x(), centre.y(), rim_z);
  if (out.edge_points < o.min_edge_points) {
    out.why_not = "the bore's edge on " + std::to_string(out.edge_points) + " of " +
                  std::to_string(o.rays) + " rays (something on the rim?)";
  } else if (std::abs(radius - bore_radius_m) > o.max_radius_error_m) {
    out.why_not =
        "a bore of " + Mm(2 * radius) + " where " + Mm(2 * bore_radius_m) + " is configured";
  } else if (out.fit_rms_m > o.max_fit_rms_m) {
    out.why_not = "the edge is " + Mm(out.fit_rms_m) + " rms off its circle";
  } else if ((centre - near.head<2>()).norm() > search_m) {
    out.why_not =
        "the bore lies " + Mm((centre - near.head<2>()).norm()) + " from where it was sought";
  } else {
    out.found = true;
  }
  return out;
}

}  // namespace binpick::perception
