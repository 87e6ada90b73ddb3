// The scanner's calibrations: its extrinsics on a sphere, its time offset to the robot's poses,
// and the sphere's centre from points on it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <binpick/perception/calibration.hpp>

#include "calibration_text.hpp"

namespace binpick::perception {

namespace {

using internal::Format;

}  // namespace

namespace {

// The scanner's pose from the nine parameters: a rotation vector (rad) and a translation (m)
// applied to the guess, then the sphere's centre.
hw::Pose ScannerPose(const hw::Pose& guess, const Eigen::Matrix<double, 9, 1>& x) {
  hw::Pose X = guess;
  const Eigen::Vector3d w = x.head<3>();
  if (w.norm() > 0) X.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()) * guess.linear();
  X.translation() = guess.translation() + x.segment<3>(3);
  return X;
}

struct SpherePoint {
  const hw::Pose* X_BaseFlange;
  Eigen::Vector3d p_Scanner;
};

void SphereResiduals(const std::vector<SpherePoint>& points, double radius, const hw::Pose& guess,
                     const Eigen::Matrix<double, 9, 1>& x, Eigen::VectorXd& r) {
  const hw::Pose X = ScannerPose(guess, x);
  const Eigen::Vector3d c = x.tail<3>();
  for (std::size_t k = 0; k < points.size(); ++k)
    r[static_cast<Eigen::Index>(k)] =
        ((*points[k].X_BaseFlange) * (X * points[k].p_Scanner) - c).norm() - radius;
}

}  // namespace

ScannerExtrinsicsResult CalibrateScannerOnSphere(const std::vector<SphereProfile>& profiles,
                                                 double sphere_radius_m, const hw::Pose& guess,
                                                 const ScannerExtrinsicsOptions& options) {
  if (!(sphere_radius_m > 0) || !std::isfinite(sphere_radius_m))
    throw CalibrationError(
        Format("scanner calibration: the sphere's radius must be positive, got "
               "%g m",
               sphere_radius_m));
  std::vector<SpherePoint> points;
  int hitting = 0;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d view = Eigen::Vector3d::Zero();
  for (const SphereProfile& profile : profiles) {
    if (profile.points_xz_m.empty()) continue;
    ++hitting;
    const hw::Pose X_BaseScanner = profile.X_BaseFlange * guess;
    view += X_BaseScanner.linear().col(2);
    for (const Eigen::Vector2d& q : profile.points_xz_m) {
      if (!q.allFinite()) continue;
      points.push_back({&profile.X_BaseFlange, Eigen::Vector3d(q.x(), 0.0, q.y())});
      centroid += X_BaseScanner * points.back().p_Scanner;
    }
  }
  if (hitting < options.min_profiles)
    throw CalibrationError("scanner calibration: " + std::to_string(hitting) +
                           " profiles hit the sphere; " + std::to_string(options.min_profiles) +
                           " are needed, from flange poses turned in several directions");
  const Eigen::Index n = static_cast<Eigen::Index>(points.size());
  centroid /= static_cast<double>(n);
  // The points lie on the side facing the scanner: the centre is a radius further along the view.
  Eigen::Matrix<double, 9, 1> x = Eigen::Matrix<double, 9, 1>::Zero();
  x.tail<3>() = centroid + sphere_radius_m * view.normalized();

  Eigen::VectorXd r(n), r_try(n), r_plus(n), r_minus(n);
  Eigen::MatrixXd J(n, 9);
  SphereResiduals(points, sphere_radius_m, guess, x, r);
  double cost = r.squaredNorm();
  double lambda = 1e-3;
  ScannerExtrinsicsResult result;
  for (int it = 0; it < options.max_iterations; ++it) {
    result.iterations = it + 1;
    for (int j = 0; j < 9; ++j) {  // central differences: 1e-7 rad or m
      Eigen::Matrix<double, 9, 1> d = Eigen::Matrix<double, 9, 1>::Zero();
      d[j] = 1e-7;
      SphereResiduals(points, sphere_radius_m, guess, x + d, r_plus);
      SphereResiduals(points, sphere_radius_m, guess, x - d, r_minus);
      J.col(j) = (r_plus - r_minus) / 2e-7;
    }
    const Eigen::Matrix<double, 9, 9> JtJ = J.transpose() * J;
    const Eigen::Matrix<double, 9, 1> Jtr = J.transpose() * r;
    bool improved = false;
    bool converged = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::Matrix<double, 9, 9> A = JtJ;
      A.diagonal() *= 1.0 + lambda;
      const Eigen::Matrix<double, 9, 1> step = A.ldlt().solve(-Jtr);
      SphereResiduals(points, sphere_radius_m, guess, x + step, r_try);
      const double c_try = r_try.squaredNorm();
      if (c_try < cost) {
        const double gain = cost - c_try;
        x += step;
        r = r_try;
        cost = c_try;
        lambda = std::max(lambda / 10, 1e-9);
        improved = true;
        converged = gain < 1e-12 * std::max(cost, 1e-18) || step.norm() < 1e-10;
      } else {
        lambda *= 10;
      }
    }
    if (!improved || converged) break;
  }
  result.X_FlangeScanner = ScannerPose(guess, x);
  result.sphere_centre_Base = x.tail<3>();
  result.points = static_cast<int>(n);
  result.rms_m = std::sqrt(cost / static_cast<double>(n));
  // Standard errors from the last Jacobian.
  const double sigma2 = cost / static_cast<double>(std::max<Eigen::Index>(1, n - 9));
  const Eigen::Matrix<double, 9, 9> JtJ = J.transpose() * J;
  const Eigen::MatrixXd normal = JtJ;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(normal);
  const double smallest = eigen.eigenvalues().minCoeff();
  const Eigen::Matrix<double, 9, 9> cov =
      smallest > 1e-12 * eigen.eigenvalues().maxCoeff()
          ? Eigen::Matrix<double, 9, 9>(sigma2 * JtJ.inverse())
          : Eigen::Matrix<double, 9, 9>::Constant(std::numeric_limits<double>::infinity());
  result.angle_sd_rad = std::sqrt(cov.diagonal().head<3>().maxCoeff());
  result.position_sd_m = std::sqrt(cov.diagonal().segment<3>(3).maxCoeff());
  if (!std::isfinite(result.position_sd_m) || !std::isfinite(result.angle_sd_rad))
    throw CalibrationError(
        "scanner calibration: the flange poses leave the scanner's pose undetermined (the fit is "
        "singular): scan the sphere from poses turned about more axes and at several standoffs");
  if (!(result.position_sd_m <= options.max_position_sd_m) ||
      !(result.angle_sd_rad <= options.max_angle_sd_rad))
    throw CalibrationError(Format(
        "scanner calibration: the flange poses leave the scanner's pose undetermined (standard "
        "errors %.3f mm and %.4f deg, at most %.3f mm accepted): scan the sphere from poses "
        "turned about more axes and at several standoffs",
        result.position_sd_m * 1e3, result.angle_sd_rad * 180.0 / M_PI,
        options.max_position_sd_m * 1e3));
  return result;
}

namespace {

struct EdgePoint {
  hw::Timestamp stamp;
  Eigen::Vector3d p_Scanner;
};

// The top of the largest step in a profile, if one is at least min_step high.
std::optional<Eigen::Vector3d> StepTop(const hw::Profile& profile, double min_step) {
  std::optional<Eigen::Vector3d> top;
  double largest = min_step;
  const hw::ProfilePoint* previous = nullptr;
  for (const hw::ProfilePoint& q : profile.points) {
    if (!q.Valid()) continue;
    if (previous) {
      const double jump = std::abs(static_cast<double>(q.z_m) - previous->z_m);
      if (jump >= largest) {
        largest = jump;
        const hw::ProfilePoint& upper = q.z_m < previous->z_m ? q : *previous;  // nearer: higher
        top = Eigen::Vector3d(upper.x_m, 0.0, upper.z_m);
      }
    }
    previous = &q;
  }
  return top;
}

// The best line through points of a plane: its normal, and the points' mean squared distance
// to it (infinite for fewer than 3).
struct Line2 {
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();
  double spread_m2 = std::numeric_limits<double>::infinity();
};
Line2 BestLine(const std::vector<Eigen::Vector2d>& xy) {
  Line2 line;
  if (xy.size() < 3) return line;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : xy) mean += p;
  mean /= static_cast<double>(xy.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector2d& p : xy) cov += (p - mean) * (p - mean).transpose();
  cov /= static_cast<double>(xy.size());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(cov);
  line.normal = eigen.eigenvectors().col(0);
  line.spread_m2 = eigen.eigenvalues()[0];
  return line;
}

// The edge points' spread about their best line (base x-y) with the poses taken `offset_s`
// before each profile's stamp; points without a pose are left out.
double LineSpread(const std::vector<EdgePoint>& edge, const hw::PoseHistory& poses,
                  const hw::Pose& X_FlangeScanner, double offset_s) {
  std::vector<Eigen::Vector2d> xy;
  xy.reserve(edge.size());
  const hw::Timestamp shift = hw::FromSeconds(offset_s);
  for (const EdgePoint& e : edge) {
    const std::optional<hw::Pose> X = poses.TryAt(e.stamp - shift);
    if (X) xy.push_back(((*X) * X_FlangeScanner * e.p_Scanner).head<2>());
  }
  return BestLine(xy).spread_m2;
}

}  // namespace

TimeOffsetResult EstimateTimeOffset(const std::vector<hw::Profile>& profiles,
                                    const hw::PoseHistory& X_BaseFlange,
                                    const hw::Pose& X_FlangeScanner,
                                    const TimeOffsetOptions& options) {
  std::vector<EdgePoint> edge;
  for (const hw::Profile& profile : profiles)
    if (const std::optional<Eigen::Vector3d> top = StepTop(profile, options.min_step_m))
      edge.push_back({profile.stamp, *top});
  TimeOffsetResult result;
  result.edge_points = static_cast<int>(edge.size());
  if (result.edge_points < options.min_edge_points)
    throw CalibrationError(Format(
        "time offset: %g profiles show a step of %.1f mm or more; %g are needed: sweep over the "
        "edge, both ways",
        static_cast<double>(edge.size()), options.min_step_m * 1e3,
        static_cast<double>(options.min_edge_points)));
  // Both directions across the edge: the scanner's velocity against the edge points' line.
  std::vector<Eigen::Vector2d> xy;
  std::vector<Eigen::Vector2d> velocity;
  const hw::Timestamp dt = std::chrono::milliseconds(5);
  for (const EdgePoint& e : edge) {
    const std::optional<hw::Pose> a = X_BaseFlange.TryAt(e.stamp - dt);
    const std::optional<hw::Pose> b = X_BaseFlange.TryAt(e.stamp + dt);
    const std::optional<hw::Pose> X = X_BaseFlange.TryAt(e.stamp);
    if (!a || !b || !X) continue;
    xy.push_back(((*X) * X_FlangeScanner * e.p_Scanner).head<2>());
    velocity.push_back(((*b) * X_FlangeScanner).translation().head<2>() -
                       ((*a) * X_FlangeScanner).translation().head<2>());
  }
  if (xy.size() >= 3) {
    const Eigen::Vector2d normal = BestLine(xy).normal;
    const double limit = options.min_speed_mps * 2 * hw::ToSeconds(dt);
    for (const Eigen::Vector2d& v : velocity) {
      const double across = v.dot(normal);
      result.forward += across > limit;
      result.backward += across < -limit;
    }
  }
  if (result.forward < options.min_edge_points / 4 || result.backward < options.min_edge_points / 4)
    throw CalibrationError("time offset: the edge was swept " + std::to_string(result.forward) +
                           " times one way and " + std::to_string(result.backward) +
                           " the other: the offset needs sweeps across it in both directions");

  // A coarse search, then golden sections around the best.
  const auto spread = [&](double offset) {
    return LineSpread(edge, X_BaseFlange, X_FlangeScanner, offset);
  };
  double best = 0.0;
  double best_cost = spread(0.0);
  for (double o = -options.search_s; o <= options.search_s; o += 0.0005) {
    const double c = spread(o);
    if (c < best_cost) {
      best_cost = c;
      best = o;
    }
  }
  double lo = best - 0.0005, hi = best + 0.0005;
  const double golden = 0.5 * (std::sqrt(5.0) - 1.0);
  double a = hi - golden * (hi - lo), b = lo + golden * (hi - lo);
  double fa = spread(a), fb = spread(b);
  while (hi - lo > 1e-6) {
    if (fa < fb) {
      hi = b;
      b = a;
      fb = fa;
      a = hi - golden * (hi - lo);
      fa = spread(a);
    } else {
      lo = a;
      a = b;
      fa = fb;
      b = lo + golden * (hi - lo);
      fb = spread(b);
    }
  }
  result.offset_s = 0.5 * (lo + hi);
  result.rms_m = std::sqrt(spread(result.offset_s));
  result.rms_at_zero_m = std::sqrt(spread(0.0));
  return result;
}

Eigen::Vector3d FitSphereCentre(const std::vector<Eigen::Vector3d>& points_Base,
                                Eigen::Vector3d centre, double radius_m, int min_points) {
  for (const double band : {0.015, 0.006, 0.002}) {
    for (int it = 0; it < 10; ++it) {
      Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
      Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
      int n = 0;
      for (const Eigen::Vector3d& b : points_Base) {
        const Eigen::Vector3d d = b - centre;
        const double dist = d.norm();
        if (dist < 1e-9 || std::abs(dist - radius_m) > band) continue;
        if (b.z() < centre.z() - 0.5 * radius_m) continue;  // the post
        const Eigen::Vector3d j = -d / dist;                // d(dist)/d(centre)
        JtJ += j * j.transpose();
        Jtr += j * (dist - radius_m);
        ++n;
      }
      if (n < min_points) {
        char what[240];
        std::snprintf(what, sizeof what,
                      "scanner calibration: %d points within %.0f mm of a sphere of that size "
                      "where it should stand: is it there (--target-mm), and the mount near the "
                      "configured one?",
                      n, band * 1e3);
        throw CalibrationError(what);
      }
      const Eigen::Vector3d step = JtJ.ldlt().solve(-Jtr);
      centre += step;
      if (step.norm() < 1e-7) break;
    }
  }
  return centre;
}

}  // namespace binpick::perception
