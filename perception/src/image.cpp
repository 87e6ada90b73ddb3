#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <binpick/hw/errors.hpp>
#include <binpick/perception/image.hpp>

namespace binpick::perception {

namespace {

cv::Mat CameraMatrix(const hw::CameraIntrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx_px, 0, k.cx_px, 0, k.fy_px, k.cy_px, 0, 0, 1);
}

cv::Mat Distortion(const hw::CameraIntrinsics& k) {
  cv::Mat d(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i) d.at<double>(0, i) = k.distortion[static_cast<std::size_t>(i)];
  return d;
}

// A view of the image's pixels (no copy).
cv::Mat View(const hw::Image& image) {
  return cv::Mat(image.height, image.width, CV_8UC1,
                 const_cast<std::uint8_t*>(image.pixels.data()));
}

void CheckImage(const hw::Image& image, const char* what) {
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() !=
          static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height)) {
    throw Error(std::string("image comparison: the ") + what + " image is empty or malformed (" +
                std::to_string(image.width) + " x " + std::to_string(image.height) + " px, " +
                std::to_string(image.pixels.size()) + " bytes)");
  }
}

// Bilinear sample of a float image; NaN outside.
float Sample(const cv::Mat& f, double x, double y) {
  if (x < 0 || y < 0 || x >= f.cols - 1 || y >= f.rows - 1) return std::nanf("");
  const int x0 = static_cast<int>(x);
  const int y0 = static_cast<int>(y);
  const float ax = static_cast<float>(x - x0);
  const float ay = static_cast<float>(y - y0);
  const float* r0 = f.ptr<float>(y0);
  const float* r1 = f.ptr<float>(y0 + 1);
  return (1 - ay) * ((1 - ax) * r0[x0] + ax * r0[x0 + 1]) +
         ay * ((1 - ax) * r1[x0] + ax * r1[x0 + 1]);
}

struct Circle {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
  double rms = 0.0;
  int inliers = 0;
};

// Least-squares circle: the algebraic (Kasa) fit, then Gauss-Newton on the geometric distances,
// dropping points further than `reject` from the circle between rounds.
std::optional<Circle> FitCircle(const std::vector<Eigen::Vector2d>& points, double reject) {
  if (points.size() < 5) return std::nullopt;
  Eigen::MatrixXd A(points.size(), 3);
  Eigen::VectorXd b(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    A(static_cast<Eigen::Index>(i), 0) = points[i].x();
    A(static_cast<Eigen::Index>(i), 1) = points[i].y();
    A(static_cast<Eigen::Index>(i), 2) = 1.0;
    b(static_cast<Eigen::Index>(i)) = points[i].squaredNorm();
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(b);
  Circle c;
  c.centre = Eigen::Vector2d(s.x() / 2, s.y() / 2);
  const double r2 = s.z() + c.centre.squaredNorm();
  if (!(r2 > 0)) return std::nullopt;
  c.radius = std::sqrt(r2);
  std::vector<Eigen::Vector2d> used = points;
  for (int round = 0; round < 3; ++round) {
    for (int it = 0; it < 10; ++it) {
      Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
      Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
      for (const Eigen::Vector2d& p : used) {
        const Eigen::Vector2d d = p - c.centre;
        const double n = d.norm();
        if (n < 1e-12) continue;
        const Eigen::Vector3d J(-d.x() / n, -d.y() / n, -1.0);
        const double r = n - c.radius;
        JtJ += J * J.transpose();
        Jtr += J * r;
      }
      const Eigen::Vector3d step = JtJ.ldlt().solve(-Jtr);
      c.centre += step.head<2>();
      c.radius += step.z();
      if (step.norm() < 1e-9 * std::max(1.0, c.radius)) break;
    }
    std::vector<Eigen::Vector2d> kept;
    for (const Eigen::Vector2d& p : points) {
      if (std::abs((p - c.centre).norm() - c.radius) <= reject) kept.push_back(p);
    }
    if (kept.size() < 5) return std::nullopt;
    used = std::move(kept);
  }
  double ss = 0.0;
  for (const Eigen::Vector2d& p : used) ss += std::pow((p - c.centre).norm() - c.radius, 2);
  c.rms = std::sqrt(ss / static_cast<double>(used.size()));
  c.inliers = static_cast<int>(used.size());
  return c;
}

}  // namespace

std::optional<Eigen::Vector2d> CameraModel::Project(const Eigen::Vector3d& p_Base) const {
  const Eigen::Vector3d p = X_BaseCamera.inverse() * p_Base;
  if (!(p.z() > 1e-6)) return std::nullopt;
  std::vector<cv::Point3d> in{{p.x(), p.y(), p.z()}};
  std::vector<cv::Point2d> out;
  const cv::Mat zero = cv::Mat::zeros(3, 1, CV_64F);
  cv::projectPoints(in, zero, zero, CameraMatrix(intrinsics), Distortion(intrinsics), out);
  return Eigen::Vector2d(out[0].x, out[0].y);
}

Eigen::Vector3d CameraModel::Ray(const Eigen::Vector2d& px) const {
  std::vector<cv::Point2d> in{{px.x(), px.y()}};
  std::vector<cv::Point2d> out;
  // OpenCV's default stops after 5 fixed-point steps, short of the answer in the corners of a
  // strong lens (4e-3 px there for k1 = -0.35); iterate until the point redistorts onto the pixel.
  cv::undistortPoints(in, out, CameraMatrix(intrinsics), Distortion(intrinsics), cv::noArray(),
                      cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-6));
  return (X_BaseCamera.linear() * Eigen::Vector3d(out[0].x, out[0].y, 1.0)).normalized();
}

std::optional<Eigen::Vector3d> CameraModel::OnPlane(const Eigen::Vector2d& px,
                                                    double plane_z_m) const {
  const Eigen::Vector3d ray = Ray(px);
  const Eigen::Vector3d o = X_BaseCamera.translation();
  if (std::abs(ray.z()) < 1e-9) return std::nullopt;
  const double t = (plane_z_m - o.z()) / ray.z();
  if (!(t > 0)) return std::nullopt;
  return o + t * ray;
}

CameraModel CameraAt(const hw::CellConfig& config, const hw::Pose& X_BaseTcp) {
  CameraModel m;
  m.intrinsics = config.camera.intrinsics;
  m.X_BaseCamera =
      X_BaseTcp * config.calibration.X_FlangeTcp.inverse() * config.calibration.X_FlangeCamera;
  return m;
}

// ---- Change ----------------------------------------------------------------------------------

bool ImageChange::Near(const Eigen::Vector2d& px, double radius_px) const {
  return CountNear(px, radius_px) > 0;
}

int ImageChange::CountInRing(const Eigen::Vector2d& px, double inner_px, double radius_px) const {
  if (mask.empty()) return 0;
  const int x0 = std::max(0, static_cast<int>(std::floor(px.x() - radius_px)));
  const int x1 = std::min(width - 1, static_cast<int>(std::ceil(px.x() + radius_px)));
  const int y0 = std::max(0, static_cast<int>(std::floor(px.y() - radius_px)));
  const int y1 = std::min(height - 1, static_cast<int>(std::ceil(px.y() + radius_px)));
  int n = 0;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (mask[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
               static_cast<std::size_t>(x)] == 0)
        continue;
      const double r = std::hypot(x - px.x(), y - px.y());
      if (r >= inner_px && r <= radius_px) ++n;
    }
  }
  return n;
}

ImageChange CompareImages(const hw::Image& before, const hw::Image& after,
                          const ChangeOptions& options) {
  CheckImage(before, "first");
  CheckImage(after, "second");
  if (before.width != after.width || before.height != after.height) {
    throw Error("image comparison: the images differ in size (" + std::to_string(before.width) +
                " x " + std::to_string(before.height) + " against " + std::to_string(after.width) +
                " x " + std::to_string(after.height) + " px)");
  }
  cv::Mat a;
  cv::Mat b;
  cv::GaussianBlur(View(before), a, cv::Size(0, 0), options.blur_sigma_px);
  cv::GaussianBlur(View(after), b, cv::Size(0, 0), options.blur_sigma_px);
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  cv::Mat changed;
  cv::threshold(diff, changed, options.threshold, 255, cv::THRESH_BINARY);
  cv::morphologyEx(changed, changed, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3)));
  cv::Mat labels;
  cv::Mat stats;
  cv::Mat centroids;
  const int n = cv::connectedComponentsWithStats(changed, labels, stats, centroids, 8, CV_32S);
  ImageChange result;
  result.width = before.width;
  result.height = before.height;
  result.mask.assign(before.pixels.size(), 0);
  std::vector<bool> keep(static_cast<std::size_t>(n), false);
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < options.min_region_px) continue;
    keep[static_cast<std::size_t>(i)] = true;
    ChangedRegion r;
    r.x = stats.at<int>(i, cv::CC_STAT_LEFT);
    r.y = stats.at<int>(i, cv::CC_STAT_TOP);
    r.width = stats.at<int>(i, cv::CC_STAT_WIDTH);
    r.height = stats.at<int>(i, cv::CC_STAT_HEIGHT);
    r.area_px = area;
    r.centroid_px = Eigen::Vector2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1));
    result.regions.push_back(r);
    result.changed_px += area;
  }
  for (int y = 0; y < labels.rows; ++y) {
    const int* row = labels.ptr<int>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (row[x] > 0 && keep[static_cast<std::size_t>(row[x])]) {
        result.mask[static_cast<std::size_t>(y) * static_cast<std::size_t>(result.width) +
                    static_cast<std::size_t>(x)] = 255;
      }
    }
  }
  std::sort(result.regions.begin(), result.regions.end(),
            [](const ChangedRegion& l, const ChangedRegion& r) { return l.area_px > r.area_px; });
  return result;
}

// ---- Tube mouth -------------------------------------------------------------------------------

TubeMouth LocateTubeMouth(const hw::Image& image, const CameraModel& camera,
                          const hw::TubeConfig& tube, const TubeSearchOptions& options) {
  TubeMouth mouth;
  auto fail = [&](std::string why) {
    mouth.found = false;
    mouth.why_not = std::move(why);
    return mouth;
  };
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() !=
          static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height)) {
    return fail("the image is empty or malformed");
  }
  const Eigen::Vector3d nominal = tube.X_BaseTube.translation();
  const double plane_z = nominal.z();
  const double r_bore = tube.inner_diameter_m / 2;
  const std::optional<Eigen::Vector2d> nominal_px = camera.Project(nominal);
  if (!nominal_px) return fail("the nominal tube mouth is behind the camera");
  const double depth = (camera.X_BaseCamera.inverse() * nominal).z();
  const double m_per_px = camera.PixelSizeAt(depth);
  const double r_px = r_bore / m_per_px;
  const double search_px = (tube.mouth_uncertainty_m + 2 * r_bore) / m_per_px;
  const cv::Rect all(0, 0, image.width, image.height);
  const cv::Rect roi = cv::Rect(static_cast<int>(nominal_px->x() - search_px),
                                static_cast<int>(nominal_px->y() - search_px),
                                static_cast<int>(2 * search_px), static_cast<int>(2 * search_px)) &
                       all;
  if (roi.width < 2 * r_px || roi.height < 2 * r_px) {
    return fail("the search area about the nominal mouth lies outside the image");
  }
  cv::Mat grey;
  cv::GaussianBlur(View(image)(roi), grey, cv::Size(0, 0), 1.2);
  cv::Mat f;
  grey.convertTo(f, CV_32F);

  // Candidates: Hough circles of about the bore's radius, then the nominal centre itself.
  std::vector<cv::Vec3f> found;
  cv::HoughCircles(grey, found, cv::HOUGH_GRADIENT, 1.0, r_px, 60, 15,
                   static_cast<int>(r_px * (1 - 2 * options.radius_tolerance)),
                   static_cast<int>(std::ceil(r_px * (1 + 2 * options.radius_tolerance))));
  std::vector<Eigen::Vector2d> candidates;
  for (std::size_t i = 0; i < found.size() && i < 6; ++i)
    candidates.emplace_back(found[i][0], found[i][1]);
  if (candidates.empty()) {
    char text[120];
    std::snprintf(text, sizeof text,
                  "no circle of the bore's size (%.0f px radius) within the search area", r_px);
    return fail(text);
  }

  std::optional<TubeMouth> best;
  std::string last_why = "no candidate circle had a clean edge";
  for (const Eigen::Vector2d& c0 : candidates) {
    // The bore's edge on each ray: the strongest rise from dark (inside) to bright (the rim).
    std::vector<Eigen::Vector2d> on_plane;
    Eigen::Vector2d c_px = c0;
    for (int pass = 0; pass < 2; ++pass) {
      on_plane.clear();
      std::vector<Eigen::Vector2d> edge_px;
      for (int k = 0; k < options.rays; ++k) {
        const double phi = 2 * M_PI * k / options.rays;
        const Eigen::Vector2d dir(std::cos(phi), std::sin(phi));
        const double step = 0.25;
        const int n = static_cast<int>(0.8 * r_px / step);
        double best_g = 0.0;
        double best_t = -1.0;
        std::vector<float> profile(static_cast<std::size_t>(n + 3));
        for (int j = 0; j < n + 3; ++j) {
          const double t = 0.6 * r_px + (j - 1) * step;
          const Eigen::Vector2d p = c_px + t * dir;
          profile[static_cast<std::size_t>(j)] = Sample(f, p.x(), p.y());
        }
        std::vector<float> g(profile.size(), 0.0f);
        for (std::size_t j = 1; j + 1 < profile.size(); ++j)
          g[j] = (profile[j + 1] - profile[j - 1]) / 2;
        std::size_t jb = 0;
        for (std::size_t j = 2; j + 2 < profile.size(); ++j) {
          if (std::isnan(g[j])) continue;
          if (g[j] > best_g) {
            best_g = g[j];
            jb = j;
          }
        }
        if (jb == 0 || best_g < 3.0) continue;
        // Sub-pixel: the vertex of the parabola through the gradient's peak and its neighbours.
        const double gm = g[jb - 1];
        const double g0 = g[jb];
        const double gp = g[jb + 1];
        const double denom = gm - 2 * g0 + gp;
        const double delta = std::abs(denom) > 1e-9 ? 0.5 * (gm - gp) / denom : 0.0;
        best_t = 0.6 * r_px + (static_cast<double>(jb) - 1 + std::clamp(delta, -0.5, 0.5)) * step;
        edge_px.push_back(c_px + best_t * dir);
      }
      for (const Eigen::Vector2d& e : edge_px) {
        const Eigen::Vector2d full(e.x() + roi.x, e.y() + roi.y);
        if (const std::optional<Eigen::Vector3d> p = camera.OnPlane(full, plane_z))
          on_plane.push_back(p->head<2>());
      }
      const std::optional<Circle> fit = FitCircle(on_plane, 0.3 * r_bore);
      if (!fit) break;
      // Re-centre the rays on the fitted circle for the second pass.
      const std::optional<Eigen::Vector2d> cp =
          camera.Project(Eigen::Vector3d(fit->centre.x(), fit->centre.y(), plane_z));
      if (!cp) break;
      c_px = *cp - Eigen::Vector2d(roi.x, roi.y);
    }
    const std::optional<Circle> fit = FitCircle(on_plane, 0.3 * r_bore);
    if (!fit) {
      last_why = "too few edge points on a candidate circle";
      continue;
    }
    char text[200];
    if (std::abs(fit->radius - r_bore) > options.radius_tolerance * r_bore) {
      std::snprintf(text, sizeof text,
                    "the best circle's radius of %.2f mm is not the bore's %.2f mm",
                    fit->radius * 1e3, r_bore * 1e3);
      last_why = text;
      continue;
    }
    if (fit->inliers < options.min_inliers * options.rays) {
      std::snprintf(text, sizeof text, "only %d of %d rays found the bore's edge", fit->inliers,
                    options.rays);
      last_why = text;
      continue;
    }
    TubeMouth m;
    m.found = true;
    m.centre_Base = Eigen::Vector3d(fit->centre.x(), fit->centre.y(), plane_z);
    m.radius_m = fit->radius;
    m.fit_rms_m = fit->rms;
    m.edge_points = fit->inliers;
    m.centre_px = *camera.Project(m.centre_Base);
    m.radius_px = fit->radius / m_per_px;
    m.offset_m = (m.centre_Base - nominal).head<2>().norm();
    if (m.offset_m > tube.mouth_uncertainty_m + r_bore) {
      std::snprintf(text, sizeof text,
                    "a bore-sized circle %.1f mm from the nominal mouth, beyond its %.1f mm "
                    "uncertainty",
                    m.offset_m * 1e3, tube.mouth_uncertainty_m * 1e3);
      last_why = text;
      continue;
    }
    if (!best || m.fit_rms_m * best->edge_points < best->fit_rms_m * m.edge_points) best = m;
  }
  if (!best) return fail(last_why);
  return *best;
}

}  // namespace binpick::perception
