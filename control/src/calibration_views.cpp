// The calibration session's camera views: planned, recorded, loaded, solved (camera, hand-eye).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include <binpick/control/boat_scan.hpp>
#include <binpick/hw/cell_config.hpp>
#include <binpick/hw/errors.hpp>
#include <binpick/hw/files.hpp>
#include <binpick/hw/png.hpp>
#include <binpick/perception/calibration.hpp>
#include <binpick/perception/cloud.hpp>
#include <binpick/perception/image.hpp>

#include "calibration_common.hpp"
#include "calibration_session.hpp"
#include "clear_output.hpp"
#include "config_edit.hpp"
#include "json_numbers.hpp"
#include "pictures.hpp"

namespace binpick::control::internal {

using Kind = CalibrationKind;
using namespace calibration;

namespace {

// ---- Camera views -------------------------------------------------------------------------------

// The camera's poses for the views: looking at points round the board's centre from 330 to
// 440 mm, tilted up to 35 deg from the vertical towards every side, turned up to 20 deg about the
// view; the first straight down. Orientations start from the camera home's, so that the arm's
// configuration stays the same.
std::vector<hw::Pose> PlanCameraViews(const hw::CellConfig& cfg, const Targets& t, int n) {
  const hw::Pose X_home = cfg.robot.X_BaseTcp_camera_home * cfg.calibration.X_FlangeTcp.inverse() *
                          cfg.calibration.X_FlangeCamera;
  const Eigen::Matrix3d R_home = X_home.linear();
  std::vector<hw::Pose> poses;
  const double tilts[] = {0, 14, 22, 30, 38};
  for (int k = 0; k < n; ++k) {
    const double tilt = hw::DegToRad(tilts[k % 5]);
    const double azimuth = hw::DegToRad(137.5 * k);
    const double roll = hw::DegToRad(10.0 * ((k * 3) % 5 - 2));
    const double distance = 0.33 + 0.11 * ((k * 7) % 4) / 3.0;
    // The board moved about the image, towards its edges and corners as far as it still fits
    // (distortion and the principal point show there).
    const hw::CameraIntrinsics& in = cfg.camera.intrinsics;
    const Eigen::Vector3d bx = t.X_BaseBoard.linear().col(0);
    const Eigen::Vector3d by = t.X_BaseBoard.linear().col(1);
    const double half_cols = (t.board.inner_cols + 3) * t.board.square_m / 2;  // and the margin
    const double half_rows = (t.board.inner_rows + 3) * t.board.square_m / 2;
    const auto free = [&](const Eigen::Vector3d& axis, double half_image_px, double f_px) {
      const double board = std::abs(axis.dot(bx)) * half_cols + std::abs(axis.dot(by)) * half_rows;
      return std::max(0.0, distance * half_image_px / f_px - board);
    };
    const double free_x = free(R_home.col(0), in.width_px / 2.0, in.fx_px);
    const double free_y = free(R_home.col(1), in.height_px / 2.0, in.fy_px);
    const Eigen::Vector3d aim = t.board_centre +
                                0.7 * free_x * std::cos(2.4 * k + 1) * R_home.col(0) +
                                0.7 * free_y * std::sin(1.7 * k) * R_home.col(1);
    const Eigen::Vector3d z(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth),
                            -std::cos(tilt));
    const Eigen::Matrix3d align =
        Eigen::Quaterniond::FromTwoVectors(R_home.col(2), z).toRotationMatrix();
    hw::Pose X = hw::Pose::Identity();
    X.linear() = align * R_home * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ());
    X.translation() = aim - distance * z;
    poses.push_back(X * cfg.calibration.X_FlangeCamera.inverse() * cfg.calibration.X_FlangeTcp);
  }
  return poses;
}

}  // namespace

void RecordCameraViews(std::ostream& err, Rig& rig, const hw::CellConfig& cfg, const Targets& t,
                       const CalibrationSettings& a, const std::filesystem::path& dir, Kind kind) {
  nlohmann::json views = nlohmann::json::array();
  const std::vector<hw::Pose> plan = PlanCameraViews(cfg, t, a.views);
  for (std::size_t k = 0; k < plan.size(); ++k) {
    const hw::CommandResult r =
        rig.Robot().Execute(hw::CameraPoseCommand{plan[k]}, std::chrono::milliseconds(120000));
    if (!r.Ok()) {
      if (r.status == hw::CommandStatus::kRefused) {
        err << "view " << k + 1 << "/" << plan.size() << ": skipped (" << r.detail << ")\n";
        continue;
      }
      throw Error("the robot did not reach view " + std::to_string(k + 1) + ": " +
                  std::string(hw::ToString(r.status)) + " " + r.detail);
    }
    const hw::Image image = rig.Camera()->Grab(std::chrono::milliseconds(3000));
    const hw::RobotState state = rig.Robot().LatestState();
    char name[40];
    std::snprintf(name, sizeof name, "view_%02zu.png", k);
    hw::WriteGreyPng(image, dir / name);
    views.push_back(
        {{"image", name},
         {"X_BaseFlange", PoseJson(state.X_BaseTcp * cfg.calibration.X_FlangeTcp.inverse())}});
    err << "view " << k + 1 << "/" << plan.size() << ": " << name << "\n" << std::flush;
  }
  nlohmann::json record = {
      {"kind", NameOf(kind)}, {"config", cfg.source.string()}, {"views", views}};
  record.update(TargetJson(t, kind));
  WriteText(dir / "views.json", record.dump(2) + "\n");
}

ViewsRecord ParseViewsJson(std::string_view text, const std::string& name) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw Error(name + ": not JSON: " + e.what());
  }
  ViewsRecord v;
  try {
    const auto& b = j.at("board");
    const std::string at = name + ": board";
    v.board.inner_cols = static_cast<int>(JsonInteger(b, "inner_cols", 3, 100, at));
    v.board.inner_rows = static_cast<int>(JsonInteger(b, "inner_rows", 3, 100, at));
    v.board.square_m = JsonReal(b, "square_mm", 0.1, 500, at) * 1e-3;
  } catch (const nlohmann::json::exception& e) {
    throw Error(name + ": board: " + e.what());
  }
  try {
    v.board.Check();
  } catch (const Error& e) {
    throw Error(name + ": board: " + e.what());
  }
  if (!j.contains("views") || !j["views"].is_array())
    throw Error(name + ": views: expected a list of views");
  const nlohmann::json& list = j["views"];
  for (std::size_t k = 0; k < list.size(); ++k) {
    const std::string where = name + ": views[" + std::to_string(k) + "]";
    std::string image;
    nlohmann::json pose;
    try {
      image = list[k].at("image").get<std::string>();
      pose = list[k].at("X_BaseFlange");
    } catch (const nlohmann::json::exception& e) {
      throw Error(where + ": " + e.what());
    }
    // A picture of the folder, by its plain name: never a path out of it.
    if (image.empty() || image.find('/') != std::string::npos || image == "." || image == ".." ||
        image.find('\0') != std::string::npos)
      throw Error(where + ": image: '" + image + "' is not a file name in the folder");
    v.images.push_back(image);
    v.X_BaseFlange.push_back(PoseFromJson(pose, where + ".X_BaseFlange"));
  }
  return v;
}

RecordedViews LoadViews(const std::filesystem::path& dir, std::ostream& err) {
  const std::filesystem::path file = dir / "views.json";
  if (!std::filesystem::exists(file))
    throw Error("'" + file.string() + "' cannot be read: record views first");
  const ViewsRecord record = ParseViewsJson(hw::ReadRegularFile(file, 64u << 20), file.string());
  RecordedViews v;
  v.board = record.board;
  for (std::size_t k = 0; k < record.images.size(); ++k) {
    const std::string where = file.string() + ": views[" + std::to_string(k) + "]";
    const std::string& name = record.images[k];
    const hw::Pose& X = record.X_BaseFlange[k];
    const hw::Image image = hw::ReadGreyPng(dir / name);
    if (v.width == 0) {
      v.width = image.width;
      v.height = image.height;
    } else if (image.width != v.width || image.height != v.height) {
      throw Error(where + ": " + name + " is " + std::to_string(image.width) + " x " +
                  std::to_string(image.height) + " px, the first view " + std::to_string(v.width) +
                  " x " + std::to_string(v.height));
    }
    perception::CornerView c =
        perception::FindCheckerboard(image.pixels, image.width, image.height, v.board);
    err << name << ": " << (c.found ? "board found" : "no board: " + c.why_not) << "\n";
    v.X_BaseFlange.push_back(X);
    v.corners.push_back(std::move(c));
    v.images.push_back(name);
  }
  return v;
}

// ---- Solving ------------------------------------------------------------------------------------

Outcome SolveCamera(const RecordedViews& v, const std::filesystem::path& dir,
                    const std::optional<hw::CellConfig>& truth) {
  const perception::IntrinsicsResult r =
      perception::CalibrateIntrinsics(v.corners, v.board, v.width, v.height);
  const hw::CameraIntrinsics& k = r.intrinsics;
  Outcome o;
  int rejected = 0;
  int worst = -1;
  nlohmann::json per_view = nlohmann::json::array();
  for (const perception::ViewResidual& w : r.views) {
    const bool found = v.corners[static_cast<std::size_t>(w.view)].found;
    rejected += found && w.rejected;
    if (found && !w.rejected &&
        (worst < 0 || w.rms_px > r.views[static_cast<std::size_t>(worst)].rms_px))
      worst = w.view;
    per_view.push_back({{"image", v.images[static_cast<std::size_t>(w.view)]},
                        {"found", found},
                        {"rejected", found && w.rejected},
                        {"rms_px", w.rms_px},
                        {"max_px", w.max_px}});
  }
  o.edits = {
      {"camera.intrinsics.width_px", std::to_string(k.width_px)},
      {"camera.intrinsics.height_px", std::to_string(k.height_px)},
      {"camera.intrinsics.fx_px", Fmt("%.3f", k.fx_px)},
      {"camera.intrinsics.fy_px", Fmt("%.3f", k.fy_px)},
      {"camera.intrinsics.cx_px", Fmt("%.3f", k.cx_px)},
      {"camera.intrinsics.cy_px", Fmt("%.3f", k.cy_px)},
      {"camera.intrinsics.distortion", Fmt("[%.6f, %.6f, %.6f, %.6f, ", k.distortion[0],
                                           k.distortion[1], k.distortion[2], k.distortion[3]) +
                                           Fmt("%.6f]", k.distortion[4])},
      {"calibration.residuals.camera", RecordYaml({{"rms_px", r.rms_px},
                                                   {"views_used", r.kept},
                                                   {"views_rejected", rejected},
                                                   {"fx_sd_px", r.fx_sd_px},
                                                   {"cx_sd_px", r.cx_sd_px},
                                                   {"cy_sd_px", r.cy_sd_px}})}};
  o.lines.push_back(Fmt("intrinsics: fx %.2f px, fy %.2f px, cx %.2f px, cy %.2f px", k.fx_px,
                        k.fy_px, k.cx_px, k.cy_px));
  o.lines.push_back(Fmt("distortion: k1 %.5f, k2 %.5f, p1 %.6f, p2 %.6f", k.distortion[0],
                        k.distortion[1], k.distortion[2], k.distortion[3]));
  o.lines.push_back(Fmt("reprojection: rms %.3f px over %g views kept (%g rejected)", r.rms_px,
                        r.kept, rejected));
  o.json = {{"intrinsics",
             {{"fx_px", k.fx_px},
              {"fy_px", k.fy_px},
              {"cx_px", k.cx_px},
              {"cy_px", k.cy_px},
              {"distortion", k.distortion}}},
            {"rms_px", r.rms_px},
            {"views", per_view}};
  if (truth) {
    const hw::CameraIntrinsics& t = truth->camera.intrinsics;
    const double fx_pc = 100.0 * (k.fx_px - t.fx_px) / t.fx_px;
    const double fy_pc = 100.0 * (k.fy_px - t.fy_px) / t.fy_px;
    const double pp = std::hypot(k.cx_px - t.cx_px, k.cy_px - t.cy_px);
    o.lines.push_back(
        Fmt("against the twin's truth: fx %+.3f %%, fy %+.3f %%, principal point %.2f px off",
            fx_pc, fy_pc, pp));
    o.json["error_against_truth"] = {
        {"fx_percent", fx_pc}, {"fy_percent", fy_pc}, {"principal_point_px", pp}};
  }
  if (worst >= 0) {
    // The worst view's corners through the model: its pose from PnP with the new intrinsics.
    const perception::CornerView& c = v.corners[static_cast<std::size_t>(worst)];
    const hw::Pose X_CB = r.X_CameraBoard[static_cast<std::size_t>(worst)];
    const perception::CameraModel camera{k, hw::Pose::Identity()};
    std::vector<Eigen::Vector2d> model;
    for (const Eigen::Vector3d& p : v.board.Corners())
      model.push_back(camera.Project(X_CB * p).value_or(Eigen::Vector2d(-1, -1)));
    WriteResidualPng(hw::ReadGreyPng(dir / v.images[static_cast<std::size_t>(worst)]), c.corners_px,
                     model, dir / "camera_residuals.png");
    o.lines.push_back("picture of the worst view's residuals (x50): " +
                      (dir / "camera_residuals.png").string());
  }
  return o;
}

Outcome SolveHandEye(const RecordedViews& v, const hw::CellConfig& cfg,
                     const std::filesystem::path& dir, const std::optional<hw::CellConfig>& truth) {
  const hw::CameraIntrinsics& k = cfg.camera.intrinsics;
  std::vector<hw::Pose> flange;
  std::vector<hw::Pose> board;
  std::vector<perception::CornerView> corners;
  int not_found = 0;
  // One board frame in every view: a view whose board comes out turned half a turn against the
  // first (through the nominal mount) is counted from the other corner.
  std::optional<Eigen::Matrix3d> first;
  for (std::size_t i = 0; i < v.corners.size(); ++i) {
    if (!v.corners[i].found) {
      ++not_found;
      continue;
    }
    perception::CornerView c = v.corners[i];
    hw::Pose X_CB = perception::BoardInCamera(c, v.board, k);
    const Eigen::Matrix3d R = (v.X_BaseFlange[i] * cfg.calibration.X_FlangeCamera * X_CB).linear();
    if (first && (first->col(0).dot(R.col(0)) < 0)) {
      c = perception::Reversed(c);
      X_CB = perception::BoardInCamera(c, v.board, k);
    }
    if (!first) first = R;
    flange.push_back(v.X_BaseFlange[i]);
    board.push_back(X_CB);
    corners.push_back(std::move(c));
  }
  if (flange.size() < 5)
    throw perception::CalibrationError(
        "hand-eye calibration: " + std::to_string(flange.size()) + " of " +
        std::to_string(v.corners.size()) + " views show the board (" + std::to_string(not_found) +
        " without it); 5 are needed, with the flange turned about different axes");
  const perception::HandEyeResult closed = perception::CalibrateHandEye(flange, board);
  const perception::HandEyeRefinement r =
      perception::RefineHandEye(flange, corners, v.board, k, closed);
  Outcome o;
  const hw::KukaPose kp = hw::ToKuka(r.X_FlangeCamera);
  o.edits = {{"calibration.X_FlangeCamera", PoseYamlOf(r.X_FlangeCamera)},
             {"calibration.residuals.hand_eye",
              RecordYaml({{"reprojection_rms_px", r.rms_px},
                          {"reprojection_max_px", r.max_px},
                          {"position_sd_mm", r.position_sd_m * 1e3},
                          {"angle_sd_deg", hw::RadToDeg(r.angle_sd_rad)},
                          {"views", static_cast<double>(flange.size())}})}};
  o.lines.push_back("X_FlangeCamera: " + hw::FormatKuka(kp));
  o.lines.push_back(
      Fmt("closed form (Tsai-Lenz): board poses agree within %.3f mm, %.3f deg; "
          "reprojection %.3f px rms",
          closed.max_position_residual_m * 1e3, hw::RadToDeg(closed.max_angle_residual_rad),
          r.rms_px_before));
  o.lines.push_back(Fmt("refined on the corners: reprojection %.3f px rms (worst %.3f px) over "
                        "%g corners; standard errors %.2f um",
                        r.rms_px, r.max_px, r.corners, r.position_sd_m * 1e6) +
                    Fmt(", %.5f deg", hw::RadToDeg(r.angle_sd_rad)));
  o.json = {{"X_FlangeCamera", PoseJson(r.X_FlangeCamera)},
            {"X_FlangeCamera_closed_form", PoseJson(closed.X_FlangeCamera)},
            {"X_BaseBoard", PoseJson(r.X_BaseBoard)},
            {"reprojection_rms_px", r.rms_px},
            {"reprojection_rms_px_closed_form", r.rms_px_before},
            {"views_used", flange.size()}};
  if (truth) {
    const hw::Pose& t = truth->calibration.X_FlangeCamera;
    const double dp = (r.X_FlangeCamera.translation() - t.translation()).norm() * 1e3;
    const double da = AngleDeg(r.X_FlangeCamera.linear(), t.linear());
    const double dp0 = (closed.X_FlangeCamera.translation() - t.translation()).norm() * 1e3;
    const double da0 = AngleDeg(closed.X_FlangeCamera.linear(), t.linear());
    o.lines.push_back(
        Fmt("against the twin's truth: %.3f mm, %.4f deg (closed form alone: %.3f mm, %.4f deg)",
            dp, da, dp0, da0));
    o.json["error_against_truth"] = {{"position_mm", dp},
                                     {"angle_deg", da},
                                     {"closed_form_position_mm", dp0},
                                     {"closed_form_angle_deg", da0}};
  }
  (void)dir;
  return o;
}

}  // namespace binpick::control::internal
