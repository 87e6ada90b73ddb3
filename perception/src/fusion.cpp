#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <binpick/perception/fusion.hpp>

namespace binpick::perception {

namespace {

constexpr double kPi = 3.14159265358979323846;

// Any unit vector square to a.
Eigen::Vector3d Across(const Eigen::Vector3d& a) {
  const Eigen::Vector3d helper =
      std::abs(a.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  return a.cross(helper).normalized();
}

struct Region {
  cv::Rect rect;
  cv::Mat dx, dy, edges;  // over rect
};

// The detection's cylinder projected: the bounding box of both end rims, with the margin.
std::optional<cv::Rect> ProjectedBox(const Detection& d, const CameraModel& camera,
                                     const hw::PelletConfig& pellet, double margin, int width,
                                     int height) {
  const Eigen::Vector3d a = d.axis_Base.normalized();
  const Eigen::Vector3d u = Across(a);
  const Eigen::Vector3d v = a.cross(u);
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (const double end : {-0.5, 0.5}) {
    for (int k = 0; k < 16; ++k) {
      const double phi = 2 * kPi * k / 16;
      const Eigen::Vector3d p = d.centre_Base + end * pellet.length_m * a +
                                pellet.diameter_m / 2 * (std::cos(phi) * u + std::sin(phi) * v);
      const std::optional<Eigen::Vector2d> px = camera.Project(p);
      if (!px) return std::nullopt;
      x0 = std::min(x0, px->x());
      y0 = std::min(y0, px->y());
      x1 = std::max(x1, px->x());
      y1 = std::max(y1, px->y());
    }
  }
  const int left = static_cast<int>(std::floor(x0 - margin));
  const int top = static_cast<int>(std::floor(y0 - margin));
  const int right = static_cast<int>(std::ceil(x1 + margin));
  const int bottom = static_cast<int>(std::ceil(y1 + margin));
  const cv::Rect box =
      cv::Rect(left, top, right - left + 1, bottom - top + 1) & cv::Rect(0, 0, width, height);
  if (box.width < 8 || box.height < 8) return std::nullopt;
  return box;
}

Region EdgesIn(const cv::Mat& grey, const cv::Rect& rect, const FusionOptions& o) {
  Region r;
  r.rect = rect;
  const cv::Mat roi = grey(rect);
  cv::Sobel(roi, r.dx, CV_16S, 1, 0, 3);
  cv::Sobel(roi, r.dy, CV_16S, 0, 1, 3);
  cv::Canny(r.dx, r.dy, r.edges, o.canny_low, o.canny_high, true);
  return r;
}

// The end circle's centre by a gradient Hough transform: each edge pixel votes at the expected
// radius along its gradient, both ways (a dark end on bright, or bright on dark); then a
// least-squares circle through the edge pixels near the best centre. Coordinates of the image.
struct Circle {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double radius = 0.0;
  double support = 0.0;  // of the circumference with edge pixels on it
};

std::optional<Circle> FindCircle(const Region& r, const Eigen::Vector2d& expected_px,
                                 double radius_px, double max_shift_px, const FusionOptions& o) {
  cv::Mat votes = cv::Mat::zeros(r.edges.size(), CV_32F);
  const double r_lo = radius_px * (1.0 - o.radius_tolerance);
  const double r_hi = radius_px * (1.0 + o.radius_tolerance);
  std::vector<Eigen::Vector2d> edge_points;
  for (int y = 0; y < r.edges.rows; ++y) {
    for (int x = 0; x < r.edges.cols; ++x) {
      if (!r.edges.at<unsigned char>(y, x)) continue;
      edge_points.emplace_back(x, y);
      Eigen::Vector2d g(r.dx.at<short>(y, x), r.dy.at<short>(y, x));
      if (g.norm() < 1e-9) continue;
      g.normalize();
      for (double rad = r_lo; rad <= r_hi; rad += 0.5) {
        for (const double sign : {-1.0, 1.0}) {
          const int cx = static_cast<int>(std::lround(x + sign * rad * g.x()));
          const int cy = static_cast<int>(std::lround(y + sign * rad * g.y()));
          if (cx >= 0 && cy >= 0 && cx < votes.cols && cy < votes.rows)
            votes.at<float>(cy, cx) += 1.0f;
        }
      }
    }
  }
  if (edge_points.size() < 8) return std::nullopt;
  cv::GaussianBlur(votes, votes, cv::Size(5, 5), 1.0);
  const Eigen::Vector2d e(expected_px.x() - r.rect.x, expected_px.y() - r.rect.y);
  double best = 0.0;
  Eigen::Vector2d at = e;
  for (int y = 0; y < votes.rows; ++y) {
    for (int x = 0; x < votes.cols; ++x) {
      if ((Eigen::Vector2d(x, y) - e).norm() > max_shift_px) continue;
      if (votes.at<float>(y, x) > best) {
        best = votes.at<float>(y, x);
        at = Eigen::Vector2d(x, y);
      }
    }
  }
  if (best <= 0.0) return std::nullopt;
  // Kasa's algebraic fit to the edge pixels within 2 px of the voted circle.
  Circle c;
  c.centre = at;
  c.radius = radius_px;
  for (int round = 0; round < 2; ++round) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    int n = 0;
    for (const Eigen::Vector2d& p : edge_points) {
      if (std::abs((p - c.centre).norm() - c.radius) > 2.0) continue;
      const Eigen::Vector3d row(p.x(), p.y(), 1.0);
      A += row * row.transpose();
      b += row * (-(p.squaredNorm()));
      ++n;
    }
    if (n < 8) return std::nullopt;
    const Eigen::Vector3d s = A.ldlt().solve(b);
    const Eigen::Vector2d centre(-s.x() / 2, -s.y() / 2);
    const double rr = centre.squaredNorm() - s.z();
    if (!(rr > 0)) return std::nullopt;
    c.centre = centre;
    c.radius = std::sqrt(rr);
  }
  if (c.radius < r_lo || c.radius > r_hi) return std::nullopt;
  std::vector<bool> covered(36, false);
  for (const Eigen::Vector2d& p : edge_points) {
    if (std::abs((p - c.centre).norm() - c.radius) > 1.5) continue;
    const double phi = std::atan2(p.y() - c.centre.y(), p.x() - c.centre.x()) + kPi;
    covered[static_cast<std::size_t>(std::min(35.0, phi / (2 * kPi) * 36))] = true;
  }
  c.support = static_cast<double>(std::count(covered.begin(), covered.end(), true)) / 36.0;
  if (c.support < o.min_circle_support) return std::nullopt;
  c.centre += Eigen::Vector2d(r.rect.x, r.rect.y);
  return c;
}

// The base edge near an end: a line square to the projected axis (direction u) near p_end; where
// it crosses the axis line through p_centre. Image coordinates.
std::optional<Eigen::Vector2d> FindBaseEdge(const cv::Mat& grey, const Eigen::Vector2d& p_centre,
                                            const Eigen::Vector2d& p_end, const Eigen::Vector2d& u,
                                            double diameter_px, double max_shift_px,
                                            const FusionOptions& o) {
  const double half = diameter_px / 2 + max_shift_px + 3;
  const cv::Rect rect = cv::Rect(static_cast<int>(std::floor(p_end.x() - half)),
                                 static_cast<int>(std::floor(p_end.y() - half)),
                                 static_cast<int>(2 * half) + 1, static_cast<int>(2 * half) + 1) &
                        cv::Rect(0, 0, grey.cols, grey.rows);
  if (rect.width < 8 || rect.height < 8) return std::nullopt;
  const Region r = EdgesIn(grey, rect, o);
  std::vector<cv::Vec2f> lines;
  const int threshold = std::max(6, static_cast<int>(o.min_line_support * diameter_px));
  cv::HoughLines(r.edges, lines, 1, kPi / 180, threshold);
  const double expected = std::atan2(u.y(), u.x());
  std::optional<Eigen::Vector2d> best;
  double best_distance = max_shift_px;
  for (const cv::Vec2f& l : lines) {
    const double theta = l[1];
    // The line's normal must lie along u (modulo a half turn).
    double diff = std::fmod(std::abs(theta - expected), kPi);
    diff = std::min(diff, kPi - diff);
    if (diff > o.line_angle_deg * kPi / 180) continue;
    const Eigen::Vector2d n(std::cos(theta), std::sin(theta));
    const double rho = l[0] + n.dot(Eigen::Vector2d(rect.x, rect.y));  // in image coordinates
    const double nu = n.dot(u);
    if (std::abs(nu) < 1e-6) continue;
    const double s = (rho - n.dot(p_centre)) / nu;
    const Eigen::Vector2d q = p_centre + s * u;
    const double distance = (q - p_end).norm();
    if (distance <= best_distance) {
      best_distance = distance;
      best = q;
    }
  }
  return best;
}

// The parameter t of the point of the line p + t a nearest the ray o + s r (r, a unit).
std::optional<double> NearestOnAxis(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& o, const Eigen::Vector3d& r) {
  const double b = a.dot(r);
  const double denom = 1.0 - b * b;
  if (denom < 1e-6) return std::nullopt;  // the axis along the view
  const Eigen::Vector3d w = p - o;
  return (b * r.dot(w) - a.dot(w)) / denom;
}

}  // namespace

void AddFusionStats(FusionStats& total, const FusionStats& one) {
  const int refined = total.circles + total.lines;
  const int more = one.circles + one.lines;
  if (refined + more > 0)
    total.mean_shift_m =
        (total.mean_shift_m * refined + one.mean_shift_m * more) / (refined + more);
  total.detections += one.detections;
  total.complete += one.complete;
  total.circles += one.circles;
  total.lines += one.lines;
  total.no_edge += one.no_edge;
  total.too_far += one.too_far;
  total.not_tried += one.not_tried;
}

std::string DescribeFusion(const FusionStats& s) {
  char text[240];
  std::snprintf(text, sizeof text,
                "of %d detections %d were whole (kept), %d refined (%d by an end circle, %d by a "
                "base edge), %d without an edge, %d too far, %d not in the image",
                s.detections, s.complete, s.circles + s.lines, s.circles, s.lines, s.no_edge,
                s.too_far, s.not_tried);
  return text;
}

DetectResult Fuse(const DetectResult& scan, const hw::Image& image, const CameraModel& camera,
                  const hw::PelletConfig& pellet, const FusionOptions& o, FusionStats* stats,
                  std::vector<FusionOutcome>* outcomes) {
  DetectResult out = scan;
  FusionStats st;
  st.detections = static_cast<int>(scan.detections.size());
  if (outcomes) outcomes->assign(scan.detections.size(), FusionOutcome::kNotTried);
  if (image.width <= 0 || image.height <= 0 ||
      image.pixels.size() != static_cast<std::size_t>(image.width) * image.height ||
      image.width != camera.intrinsics.width_px || image.height != camera.intrinsics.height_px) {
    st.not_tried = st.detections;
    if (stats) *stats = st;
    return out;
  }
  const cv::Mat grey(image.height, image.width, CV_8UC1,
                     const_cast<std::uint8_t*>(image.pixels.data()));
  const Eigen::Vector3d eye = camera.X_BaseCamera.translation();
  double shift_sum = 0.0;
  for (std::size_t i = 0; i < out.detections.size(); ++i) {
    Detection& d = out.detections[i];
    FusionOutcome outcome = FusionOutcome::kNotTried;
    const Eigen::Vector3d a = d.axis_Base.normalized();
    const double w3 = std::clamp(d.coverage, 0.0, 1.0);
    if (w3 >= 1.0) {
      ++st.complete;
      if (outcomes) (*outcomes)[i] = FusionOutcome::kComplete;
      continue;
    }
    const std::optional<Eigen::Vector2d> p_centre = camera.Project(d.centre_Base);
    const std::optional<cv::Rect> box =
        ProjectedBox(d, camera, pellet, o.margin_px, image.width, image.height);
    if (p_centre && box) {
      const double depth = (d.centre_Base - eye).norm();
      const double px_per_m = camera.intrinsics.fx_px / depth;
      const double max_shift_px = o.max_shift_m * px_per_m + 1.0;
      if (d.posture == PelletPosture::kStanding) {
        const Eigen::Vector3d top = d.centre_Base + pellet.length_m / 2 * a;
        const std::optional<Eigen::Vector2d> p_top = camera.Project(top);
        const std::optional<Eigen::Vector2d> p_rim =
            camera.Project(top + pellet.diameter_m / 2 * Across(a));
        std::optional<Circle> circle;
        if (p_top && p_rim) {
          const Region region = EdgesIn(grey, *box, o);
          circle = FindCircle(region, *p_top, (*p_rim - *p_top).norm(), max_shift_px, o);
        }
        outcome = FusionOutcome::kNoEdge;
        if (circle) {
          const Eigen::Vector3d ray = camera.Ray(circle->centre);
          const double along = ray.dot(a);
          if (std::abs(along) > 1e-6) {
            const Eigen::Vector3d on_end = eye + ((top - eye).dot(a) / along) * ray;
            const Eigen::Vector3d shift = on_end - top;
            if (shift.norm() > o.max_shift_m) {
              outcome = FusionOutcome::kTooFar;
            } else {
              const Eigen::Vector3d move = (1.0 - w3) * shift;
              d.centre_Base += move;
              d.grasp_Base += move;
              shift_sum += move.norm();
              ++st.circles;
              outcome = FusionOutcome::kRefined;
            }
          }
        }
      } else {
        double shift_along = 0.0;
        int ends = 0;
        bool too_far = false;
        for (const double end : {-1.0, 1.0}) {
          const Eigen::Vector3d e3 = d.centre_Base + end * pellet.length_m / 2 * a;
          const std::optional<Eigen::Vector2d> p_end = camera.Project(e3);
          if (!p_end || (*p_end - *p_centre).norm() < 3.0) continue;
          const Eigen::Vector2d u = (*p_end - *p_centre).normalized();
          const std::optional<Eigen::Vector2d> q = FindBaseEdge(
              grey, *p_centre, *p_end, u, pellet.diameter_m * px_per_m, max_shift_px, o);
          if (!q) continue;
          const std::optional<double> t = NearestOnAxis(d.centre_Base, a, eye, camera.Ray(*q));
          if (!t) continue;
          const double shift = *t - end * pellet.length_m / 2;
          if (std::abs(shift) > o.max_shift_m) {
            too_far = true;
            continue;
          }
          shift_along += shift;
          ++ends;
        }
        if (ends > 0) {
          const Eigen::Vector3d move = (1.0 - w3) * (shift_along / ends) * a;
          d.centre_Base += move;
          d.grasp_Base += move;
          shift_sum += move.norm();
          ++st.lines;
          outcome = FusionOutcome::kRefined;
        } else {
          outcome = too_far ? FusionOutcome::kTooFar : FusionOutcome::kNoEdge;
        }
      }
    }
    st.not_tried += outcome == FusionOutcome::kNotTried;
    st.no_edge += outcome == FusionOutcome::kNoEdge;
    st.too_far += outcome == FusionOutcome::kTooFar;
    if (outcomes) (*outcomes)[i] = outcome;
  }
  const int refined = st.circles + st.lines;
  st.mean_shift_m = refined ? shift_sum / refined : 0.0;
  if (stats) *stats = st;
  return out;
}

}  // namespace binpick::perception
