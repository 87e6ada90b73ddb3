#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>
#include <optional>

#include <Eigen/Eigenvalues>

#include <binpick/hw/pose.hpp>
#include <binpick/perception/detect.hpp>

#include "height_map.hpp"

namespace binpick::perception {

using namespace internal;

namespace {

struct Candidate {
  Detection d;
  bool removed = false;
};

}  // namespace

DetectResult Detect(const Cloud& cloud, const hw::BoatConfig& boat, const hw::PelletConfig& pellet,
                    const DetectOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  DetectResult result;
  auto finish = [&] {
    result.latency_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
  };
  if (cloud.Size() == 0) {
    result.empty_reason = "the scan has no points";
    return finish();
  }
  if (!(o.cell_m > 0.0) || !(pellet.diameter_m > 0.0) || !(pellet.length_m > 0.0)) {
    result.empty_reason = "the cell size and the pellet's size must be positive";
    return finish();
  }
  HeightMap m = MakeHeightMap(cloud, boat, o);
  if (std::none_of(m.z.begin(), m.z.end(), [](float z) { return !std::isnan(z); })) {
    result.empty_reason = "no point of the scan is inside the boat above its floor";
    return finish();
  }
  ComputeNormalsAndEdges(m, o);
  const std::vector<bool> planar = GrowRegions(m, o);
  result.regions = static_cast<int>(planar.size());
  const std::vector<Region> regions = CollectRegions(m, result.regions);

  std::vector<Candidate> candidates;
  const double cell_area = o.cell_m * o.cell_m;
  for (std::size_t k = 0; k < regions.size(); ++k) {
    const Region& r = regions[k];
    if (static_cast<double>(r.points.size()) * cell_area < o.min_area_m2) continue;
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (const Eigen::Vector3d& nrm : r.normals) S += nrm * nrm.transpose();
    S /= static_cast<double>(r.normals.size());
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
    if (planar[k] || eig.eigenvalues()(2) > 0.985) {
      for (const Detection& d : FitEnds(r, pellet, o.cell_m)) candidates.push_back({d});
    } else {
      for (const Detection& d : FitSide(m, r, pellet, eig.eigenvectors().col(0)))
        candidates.push_back({d});
    }
  }

  // An end and a side of one pellet (slanted, or a standing pellet's visible side) are one
  // detection: the end places it better.
  const double cos_merge = std::cos(hw::DegToRad(15.0));
  for (Candidate& side : candidates) {
    if (side.d.seen != SurfaceKind::kSide) continue;
    for (Candidate& end : candidates) {
      if (end.removed || end.d.seen == SurfaceKind::kSide) continue;
      if (std::abs(end.d.axis_Base.dot(side.d.axis_Base)) < cos_merge) continue;
      const Eigen::Vector3d d = end.d.centre_Base - side.d.centre_Base;
      const double along = d.dot(side.d.axis_Base);
      const double across = (d - along * side.d.axis_Base).norm();
      if (across < 1.5e-3 && std::abs(along) < pellet.length_m) {
        side.removed = true;
        end.d.seen = SurfaceKind::kEndAndSide;
        end.d.top_m = std::max(end.d.top_m, side.d.top_m);
        break;
      }
    }
  }
  // Two hypotheses for one place: the better seen stays.
  for (Candidate& a : candidates) {
    for (Candidate& b : candidates) {
      if (&a == &b || a.removed || b.removed) continue;
      if ((a.d.centre_Base - b.d.centre_Base).norm() < 0.5 * pellet.diameter_m &&
          a.d.coverage * (a.d.seen != SurfaceKind::kSide ? 1.2 : 1.0) >=
              b.d.coverage * (b.d.seen != SurfaceKind::kSide ? 1.2 : 1.0)) {
        b.removed = true;
      }
    }
  }
  const hw::Pose& X_BaseBoat = boat.X_BaseBoat;
  for (Candidate& c : candidates) {
    if (c.removed) continue;
    Detection d = c.d;
    d.confidence = std::clamp(d.coverage, 0.0, 1.0) * std::exp(-d.fit_rms_m / 0.2e-3);
    // Into the base frame.
    d.centre_Base = X_BaseBoat * d.centre_Base;
    d.grasp_Base = X_BaseBoat * d.grasp_Base;
    d.axis_Base = X_BaseBoat.linear() * d.axis_Base;
    d.approach_Base = X_BaseBoat.linear() * d.approach_Base;
    d.posture = hw::PostureOfAxis(d.axis_Base);
    result.detections.push_back(d);
  }
  // The highest first; among pellets within a few millimetres of height, the better seen.
  std::sort(result.detections.begin(), result.detections.end(),
            [](const Detection& a, const Detection& b) {
              return a.top_m * 1e3 + 3.0 * a.confidence > b.top_m * 1e3 + 3.0 * b.confidence;
            });
  for (std::size_t i = 0; i < result.detections.size(); ++i)
    result.detections[i].rank = static_cast<int>(i) + 1;
  if (result.detections.empty()) result.empty_reason = "no region fitted a pellet";
  return finish();
}

}  // namespace binpick::perception
