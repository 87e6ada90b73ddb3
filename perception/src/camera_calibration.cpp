// The camera's calibrations: checkerboard corners, intrinsics, and the hand-eye pose (solved and
// refined).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <optional>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <binpick/perception/calibration.hpp>
#include <binpick/perception/image.hpp>

#include "calibration_text.hpp"

namespace binpick::perception {

namespace {

using internal::Format;

std::vector<cv::Point3f> BoardPoints(const Checkerboard& board) {
  std::vector<cv::Point3f> points;
  for (const Eigen::Vector3d& p : board.Corners())
    points.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                        static_cast<float>(p.z()));
  return points;
}

hw::Pose PoseOf(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);
  hw::Pose X = hw::Pose::Identity();
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) X.linear()(i, j) = r.at<double>(i, j);
    X.translation()[i] = tvec.at<double>(i);
  }
  return X;
}

// The largest angle between any two of the unit directions, deg; `lines`: a direction and its
// opposite are the same (rotation axes).
double LargestAngleDeg(const std::vector<Eigen::Vector3d>& directions, bool lines) {
  double largest = 0.0;
  for (std::size_t a = 0; a < directions.size(); ++a) {
    for (std::size_t b = a + 1; b < directions.size(); ++b) {
      const double c = directions[a].dot(directions[b]);
      largest = std::max(largest, std::acos(std::clamp(lines ? std::abs(c) : c, -1.0, 1.0)));
    }
  }
  return largest * 180.0 / M_PI;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

std::vector<Eigen::Vector3d> Checkerboard::Corners() const {
  std::vector<Eigen::Vector3d> corners;
  corners.reserve(static_cast<std::size_t>(inner_cols * inner_rows));
  for (int r = 0; r < inner_rows; ++r)
    for (int c = 0; c < inner_cols; ++c) corners.emplace_back(c * square_m, r * square_m, 0.0);
  return corners;
}

void Checkerboard::Check() const {
  if (inner_cols < 3 || inner_rows < 3 || inner_cols > 100 || inner_rows > 100)
    throw CalibrationError("checkerboard: " + std::to_string(inner_cols) + " x " +
                           std::to_string(inner_rows) +
                           " inner corners: 3 to 100 each way are needed");
  if (inner_cols == inner_rows)
    throw CalibrationError("checkerboard: a square board (" + std::to_string(inner_cols) + " x " +
                           std::to_string(inner_rows) +
                           " inner corners) is found turned by 90 degrees as often as not: use "
                           "a different number of corners each way");
  if (!(square_m > 0.0) || !(square_m <= 0.5))
    throw CalibrationError(
        Format("checkerboard: the square size must be more than 0 and at most 500 mm, got %g mm",
               square_m * 1e3));
}

CornerView FindCheckerboard(const std::vector<std::uint8_t>& pixels, int width, int height,
                            const Checkerboard& board) {
  board.Check();
  CornerView view;
  if (width <= 0 || height <= 0 ||
      pixels.size() != static_cast<std::size_t>(width) * static_cast<std::size_t>(height)) {
    view.why_not = "the image is empty or its size does not match its pixels";
    return view;
  }
  const cv::Mat image(height, width, CV_8UC1, const_cast<std::uint8_t*>(pixels.data()));
  std::vector<cv::Point2f> corners;
  const cv::Size pattern(board.inner_cols, board.inner_rows);
  if (!cv::findChessboardCorners(
          image, pattern, corners,
          cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK)) {
    view.why_not = "no " + std::to_string(board.inner_cols) + " x " +
                   std::to_string(board.inner_rows) + " checkerboard in the image";
    return view;
  }
  // The refinement's window: as large as the squares allow (a quarter of the closest corners'
  // spacing each way), for the most pixels on each corner's edges.
  double spacing = 1e9;
  const auto at = [&](int r, int c) {
    return corners[static_cast<std::size_t>(r * board.inner_cols + c)];
  };
  for (int r = 0; r < board.inner_rows; ++r) {
    for (int c = 0; c < board.inner_cols; ++c) {
      if (c + 1 < board.inner_cols) {
        const cv::Point2f d = at(r, c + 1) - at(r, c);
        spacing = std::min(spacing, static_cast<double>(std::hypot(d.x, d.y)));
      }
      if (r + 1 < board.inner_rows) {
        const cv::Point2f d = at(r + 1, c) - at(r, c);
        spacing = std::min(spacing, static_cast<double>(std::hypot(d.x, d.y)));
      }
    }
  }
  const int half = std::clamp(static_cast<int>(spacing / 4), 3, 12);
  cv::cornerSubPix(image, corners, cv::Size(half, half), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  view.found = true;
  for (const cv::Point2f& p : corners) view.corners_px.emplace_back(p.x, p.y);
  return view;
}

IntrinsicsResult CalibrateIntrinsics(const std::vector<CornerView>& views,
                                     const Checkerboard& board, int width_px, int height_px,
                                     const IntrinsicsOptions& options) {
  board.Check();
  if (width_px <= 0 || height_px <= 0)
    throw CalibrationError("camera calibration: the image size must be positive");
  const std::size_t n_corners = static_cast<std::size_t>(board.inner_cols * board.inner_rows);
  const std::vector<cv::Point3f> object = BoardPoints(board);

  // The views that show the whole board.
  std::vector<int> used;
  int not_found = 0;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const CornerView& v = views[i];
    if (!v.found) {
      ++not_found;
      continue;
    }
    if (v.corners_px.size() != n_corners)
      throw CalibrationError("camera calibration: view " + std::to_string(i) + " has " +
                             std::to_string(v.corners_px.size()) + " corners, the board " +
                             std::to_string(n_corners));
    used.push_back(static_cast<int>(i));
  }
  const auto too_few = [&](const std::string& why) {
    return CalibrationError("camera calibration: " + why + "; " +
                            std::to_string(options.min_views) +
                            " views of the whole board are needed (from different directions)");
  };
  if (static_cast<int>(used.size()) < options.min_views)
    throw too_few(std::to_string(used.size()) + " of " + std::to_string(views.size()) +
                  " views show the board" +
                  (not_found ? " (" + std::to_string(not_found) + " without it)" : ""));

  IntrinsicsResult result;
  result.views.resize(views.size());
  for (std::size_t i = 0; i < views.size(); ++i) {
    result.views[i].view = static_cast<int>(i);
    result.views[i].rejected = !views[i].found;
  }
  cv::Mat K, dist, std_intrinsics, std_extrinsics, per_view;
  std::vector<cv::Mat> rvecs, tvecs;
  for (int round = 0;; ++round) {
    std::vector<std::vector<cv::Point3f>> object_points(used.size(), object);
    std::vector<std::vector<cv::Point2f>> image_points;
    for (int i : used) {
      std::vector<cv::Point2f> pts;
      for (const Eigen::Vector2d& p : views[static_cast<std::size_t>(i)].corners_px)
        pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
      image_points.push_back(std::move(pts));
    }
    K = cv::Mat();
    dist = cv::Mat();
    result.rms_px = cv::calibrateCamera(object_points, image_points, cv::Size(width_px, height_px),
                                        K, dist, rvecs, tvecs, std_intrinsics, std_extrinsics,
                                        per_view, options.fit_k3 ? 0 : cv::CALIB_FIX_K3);
    // Each view's residuals with this model: its rms as OpenCV computed it, its worst corner.
    std::vector<double> rms;
    for (std::size_t k = 0; k < used.size(); ++k) {
      std::vector<cv::Point2f> projected;
      cv::projectPoints(object, rvecs[k], tvecs[k], K, dist, projected);
      double worst = 0.0;
      for (std::size_t j = 0; j < projected.size(); ++j)
        worst = std::max(worst, static_cast<double>(cv::norm(projected[j] - image_points[k][j])));
      ViewResidual& r = result.views[static_cast<std::size_t>(used[k])];
      r.rms_px = per_view.at<double>(static_cast<int>(k));
      r.max_px = worst;
      rms.push_back(r.rms_px);
    }
    const double limit = std::max(options.reject_floor_px, options.reject_factor * Median(rms));
    std::vector<int> kept;
    for (std::size_t k = 0; k < used.size(); ++k) {
      if (rms[k] > limit)
        result.views[static_cast<std::size_t>(used[k])].rejected = true;
      else
        kept.push_back(used[k]);
    }
    if (kept.size() == used.size()) break;
    if (static_cast<int>(kept.size()) < options.min_views)
      throw too_few(std::to_string(used.size() - kept.size()) + " of " +
                    std::to_string(used.size()) +
                    Format(" views were rejected for reprojection errors over %.2f px, leaving %g",
                           limit, static_cast<double>(kept.size())));
    if (round + 1 >= options.max_rounds)
      throw CalibrationError(Format(
          "camera calibration: after %g rounds of rejection, views still reproject worse than "
          "%.2f px (the median view: %.2f px): the corners of some views are wrong",
          static_cast<double>(options.max_rounds), limit, Median(rms)));
    used = kept;
  }

  // The board's orientations must differ: Zhang's method needs planes that are not parallel.
  std::vector<Eigen::Vector3d> normals;
  for (std::size_t k = 0; k < used.size(); ++k)
    normals.push_back(PoseOf(rvecs[k], tvecs[k]).linear().col(2));
  const double spread_deg = LargestAngleDeg(normals, false);
  if (spread_deg < options.min_tilt_spread_deg)
    throw CalibrationError(Format(
        "camera calibration: the board's orientation differs by at most %.1f deg between the "
        "views: the focal length cannot be told from the distance. Tilt the board (or the "
        "camera) so that the views' orientations differ by at least %.0f deg",
        spread_deg, options.min_tilt_spread_deg));

  hw::CameraIntrinsics& k = result.intrinsics;
  k.width_px = width_px;
  k.height_px = height_px;
  k.fx_px = K.at<double>(0, 0);
  k.fy_px = K.at<double>(1, 1);
  k.cx_px = K.at<double>(0, 2);
  k.cy_px = K.at<double>(1, 2);
  for (int i = 0; i < 5; ++i) k.distortion[static_cast<std::size_t>(i)] = dist.at<double>(i);
  result.fx_sd_px = std_intrinsics.at<double>(0);
  result.fy_sd_px = std_intrinsics.at<double>(1);
  result.cx_sd_px = std_intrinsics.at<double>(2);
  result.cy_sd_px = std_intrinsics.at<double>(3);
  const double relative = std::max(result.fx_sd_px / k.fx_px, result.fy_sd_px / k.fy_px);
  if (!(relative <= options.max_focal_relative_sd))
    throw CalibrationError(Format(
        "camera calibration: the focal length is not determined (its standard deviation is "
        "%.2f %% of it, at most %.2f %% is accepted): more views, tilted further, filling more "
        "of the image",
        relative * 100.0, options.max_focal_relative_sd * 100.0));
  result.X_CameraBoard.assign(views.size(), hw::Pose::Identity());
  for (std::size_t i = 0; i < used.size(); ++i)
    result.X_CameraBoard[static_cast<std::size_t>(used[i])] = PoseOf(rvecs[i], tvecs[i]);
  result.kept = static_cast<int>(used.size());
  return result;
}

HandEyeResult CalibrateHandEye(const std::vector<hw::Pose>& X_BaseFlange,
                               const std::vector<hw::Pose>& X_CameraBoard,
                               const HandEyeOptions& options) {
  if (X_BaseFlange.size() != X_CameraBoard.size())
    throw CalibrationError("hand-eye calibration: " + std::to_string(X_BaseFlange.size()) +
                           " robot poses but " + std::to_string(X_CameraBoard.size()) +
                           " board poses");
  const int n = static_cast<int>(X_BaseFlange.size());
  if (n < options.min_views)
    throw CalibrationError("hand-eye calibration: " + std::to_string(n) + " views; " +
                           std::to_string(options.min_views) +
                           " are needed, with the flange turned about different axes");
  // The rotation axes of the flange's motions between views (all pairs): they must span two
  // directions.
  std::vector<Eigen::Vector3d> axes;
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      const Eigen::AngleAxisd turn(X_BaseFlange[static_cast<std::size_t>(a)].linear().transpose() *
                                   X_BaseFlange[static_cast<std::size_t>(b)].linear());
      if (turn.angle() * 180.0 / M_PI >= options.min_rotation_deg) axes.push_back(turn.axis());
    }
  }
  const double spread_deg = LargestAngleDeg(axes, true);
  if (spread_deg < options.min_axis_spread_deg)
    throw CalibrationError(Format(
        "hand-eye calibration: the flange's rotations between the views are all about one axis "
        "(their axes at most %.1f deg apart): the camera's offset along it is undetermined. Turn "
        "the flange about at least two axes %.0f deg or more apart",
        spread_deg, options.min_axis_spread_deg));

  std::vector<cv::Mat> R_gripper, t_gripper, R_target, t_target;
  const auto to_cv = [](const hw::Pose& X, std::vector<cv::Mat>& R, std::vector<cv::Mat>& t) {
    cv::Mat r(3, 3, CV_64F), v(3, 1, CV_64F);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r.at<double>(i, j) = X.linear()(i, j);
      v.at<double>(i) = X.translation()[i];
    }
    R.push_back(r);
    t.push_back(v);
  };
  for (int i = 0; i < n; ++i) {
    to_cv(X_BaseFlange[static_cast<std::size_t>(i)], R_gripper, t_gripper);
    to_cv(X_CameraBoard[static_cast<std::size_t>(i)], R_target, t_target);
  }
  cv::Mat R, t;
  cv::calibrateHandEye(R_gripper, t_gripper, R_target, t_target, R, t, cv::CALIB_HAND_EYE_TSAI);
  cv::Mat rvec;
  cv::Rodrigues(R, rvec);
  HandEyeResult result;
  result.X_FlangeCamera = PoseOf(rvec, t);

  // The board in the base from every view; their mean (rotations averaged through quaternions,
  // which are close) and the spread about it.
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  Eigen::Vector4d q_sum = Eigen::Vector4d::Zero();
  std::vector<hw::Pose> boards;
  for (int i = 0; i < n; ++i) {
    const hw::Pose X = X_BaseFlange[static_cast<std::size_t>(i)] * result.X_FlangeCamera *
                       X_CameraBoard[static_cast<std::size_t>(i)];
    boards.push_back(X);
    p += X.translation() / n;
    Eigen::Quaterniond q(X.linear());
    if (q_sum.dot(q.coeffs()) < 0) q.coeffs() *= -1.0;
    q_sum += q.coeffs();
  }
  result.X_BaseBoard = hw::Pose::Identity();
  result.X_BaseBoard.translation() = p;
  result.X_BaseBoard.linear() = Eigen::Quaterniond(q_sum.normalized()).toRotationMatrix();
  for (const hw::Pose& X : boards) {
    result.max_position_residual_m =
        std::max(result.max_position_residual_m,
                 (X.translation() - result.X_BaseBoard.translation()).norm());
    result.max_angle_residual_rad =
        std::max(result.max_angle_residual_rad,
                 Eigen::AngleAxisd(result.X_BaseBoard.linear().transpose() * X.linear()).angle());
  }
  return result;
}

hw::Pose BoardInCamera(const CornerView& view, const Checkerboard& board,
                       const hw::CameraIntrinsics& intrinsics, double* rms_px) {
  board.Check();
  const std::size_t n = static_cast<std::size_t>(board.inner_cols * board.inner_rows);
  if (!view.found || view.corners_px.size() != n)
    throw CalibrationError(
        "board pose: the view does not show the whole board (" +
        (view.found ? std::to_string(view.corners_px.size()) + " corners of " + std::to_string(n)
                    : view.why_not) +
        ")");
  const std::vector<cv::Point3f> object = BoardPoints(board);
  std::vector<cv::Point2f> image;
  for (const Eigen::Vector2d& p : view.corners_px)
    image.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  const hw::CameraIntrinsics& k = intrinsics;
  const cv::Mat K = (cv::Mat_<double>(3, 3) << k.fx_px, 0, k.cx_px, 0, k.fy_px, k.cy_px, 0, 0, 1);
  const cv::Mat dist = (cv::Mat_<double>(1, 5) << k.distortion[0], k.distortion[1], k.distortion[2],
                        k.distortion[3], k.distortion[4]);
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(object, image, K, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE))
    throw CalibrationError("board pose: OpenCV's solvePnP found no pose for the corners");
  if (rms_px) {
    std::vector<cv::Point2f> projected;
    cv::projectPoints(object, rvec, tvec, K, dist, projected);
    double sum = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      const double e = cv::norm(projected[j] - image[j]);
      sum += e * e;
    }
    *rms_px = std::sqrt(sum / static_cast<double>(n));
  }
  return PoseOf(rvec, tvec);
}

CornerView Reversed(const CornerView& view) {
  CornerView r = view;
  std::reverse(r.corners_px.begin(), r.corners_px.end());
  return r;
}

namespace {

// A pose moved by six parameters: a rotation vector (rad) applied on the left, a translation (m)
// added.
hw::Pose Moved(const hw::Pose& X, const Eigen::Matrix<double, 6, 1>& d) {
  hw::Pose out = X;
  const Eigen::Vector3d w = d.head<3>();
  if (w.norm() > 0) out.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()) * X.linear();
  out.translation() = X.translation() + d.tail<3>();
  return out;
}

}  // namespace

HandEyeRefinement RefineHandEye(const std::vector<hw::Pose>& X_BaseFlange,
                                const std::vector<CornerView>& views, const Checkerboard& board,
                                const hw::CameraIntrinsics& intrinsics, const HandEyeResult& start,
                                int max_iterations) {
  board.Check();
  if (X_BaseFlange.size() != views.size())
    throw CalibrationError("hand-eye refinement: " + std::to_string(X_BaseFlange.size()) +
                           " robot poses but " + std::to_string(views.size()) + " views");
  const std::vector<Eigen::Vector3d> corners = board.Corners();
  std::vector<std::pair<std::size_t, std::size_t>> used;  // (view, corner)
  for (std::size_t v = 0; v < views.size(); ++v) {
    if (!views[v].found) continue;
    if (views[v].corners_px.size() != corners.size())
      throw CalibrationError("hand-eye refinement: view " + std::to_string(v) + " has " +
                             std::to_string(views[v].corners_px.size()) + " corners, the board " +
                             std::to_string(corners.size()));
    for (std::size_t c = 0; c < corners.size(); ++c) used.emplace_back(v, c);
  }
  if (used.size() < 12)
    throw CalibrationError("hand-eye refinement: " + std::to_string(used.size()) +
                           " corners seen; the fit of 12 parameters needs more views of the board");
  using Params = Eigen::Matrix<double, 12, 1>;
  const auto residuals = [&](const Params& x, Eigen::VectorXd& r) {
    const hw::Pose X_FC = Moved(start.X_FlangeCamera, x.head<6>());
    const hw::Pose X_BB = Moved(start.X_BaseBoard, x.tail<6>());
    r.resize(static_cast<Eigen::Index>(2 * used.size()));
    CameraModel camera{intrinsics, hw::Pose::Identity()};
    std::size_t last_view = views.size();
    for (std::size_t i = 0; i < used.size(); ++i) {
      const auto [v, c] = used[i];
      if (v != last_view) {
        camera.X_BaseCamera = X_BaseFlange[v] * X_FC;
        last_view = v;
      }
      const std::optional<Eigen::Vector2d> px = camera.Project(X_BB * corners[c]);
      // A corner behind the camera counts as far off (it cannot happen near a good start).
      const Eigen::Vector2d e =
          px ? Eigen::Vector2d(*px - views[v].corners_px[c]) : Eigen::Vector2d(1e3, 1e3);
      r[static_cast<Eigen::Index>(2 * i)] = e.x();
      r[static_cast<Eigen::Index>(2 * i + 1)] = e.y();
    }
  };
  const auto cost = [](const Eigen::VectorXd& r) { return r.squaredNorm(); };

  HandEyeRefinement out;
  out.corners = static_cast<int>(used.size());
  Params x = Params::Zero();
  Eigen::VectorXd r;
  residuals(x, r);
  out.rms_px_before = std::sqrt(cost(r) / static_cast<double>(used.size()));
  double lambda = 1e-3;
  Eigen::MatrixXd J(r.size(), 12);
  Eigen::Matrix<double, 12, 12> JtJ;
  for (int it = 0; it < max_iterations; ++it) {
    out.iterations = it + 1;
    for (int j = 0; j < 12; ++j) {
      Params xs = x;
      const double h = 1e-7;
      xs[j] += h;
      Eigen::VectorXd rs;
      residuals(xs, rs);
      J.col(j) = (rs - r) / h;
    }
    JtJ = J.transpose() * J;
    const Params g = J.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::Matrix<double, 12, 12> A = JtJ;
      A.diagonal() *= 1.0 + lambda;
      const Params step = A.ldlt().solve(-g);
      Eigen::VectorXd r_new;
      residuals(x + step, r_new);
      if (cost(r_new) < cost(r)) {
        const double gain = cost(r) - cost(r_new);
        x += step;
        r = r_new;
        lambda = std::max(lambda / 10.0, 1e-9);
        improved = true;
        if (gain < 1e-10 * cost(r) || step.norm() < 1e-12) it = max_iterations;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) break;
  }
  out.X_FlangeCamera = Moved(start.X_FlangeCamera, x.head<6>());
  out.X_BaseBoard = Moved(start.X_BaseBoard, x.tail<6>());
  out.rms_px = std::sqrt(cost(r) / static_cast<double>(used.size()));
  for (std::size_t i = 0; i < used.size(); ++i)
    out.max_px = std::max(out.max_px, r.segment<2>(static_cast<Eigen::Index>(2 * i)).norm());
  // Standard errors: the residuals' variance times the inverse normal matrix.
  const double dof = std::max(1.0, static_cast<double>(r.size()) - 12.0);
  const Eigen::Matrix<double, 12, 12> cov = JtJ.inverse() * (cost(r) / dof);
  for (int i = 0; i < 3; ++i) {
    out.angle_sd_rad = std::max(out.angle_sd_rad, std::sqrt(std::max(0.0, cov(i, i))));
    out.position_sd_m = std::max(out.position_sd_m, std::sqrt(std::max(0.0, cov(3 + i, 3 + i))));
  }
  return out;
}

}  // namespace binpick::perception
