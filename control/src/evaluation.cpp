#include "evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include <binpick/hw/pose.hpp>

namespace binpick::control::internal {

double AxisErrorDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return hw::RadToDeg(std::acos(std::min(1.0, std::abs(a.normalized().dot(b.normalized())))));
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(at);
  const double f = at - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

// Scores one scene's detections against its truth; returns the scene's record (its misses and
// wrong detections listed).
nlohmann::json ScoreScene(const std::vector<perception::Detection>& detections,
                          const std::vector<twin::PelletTruth>& truth, double diameter,
                          Score& score) {
  std::vector<bool> claimed(truth.size(), false);
  std::vector<bool> found(truth.size(), false);
  int scene_correct = 0;
  int scene_visible = 0;
  int scene_found = 0;
  nlohmann::json wrong = nlohmann::json::array();
  for (const perception::Detection& d : detections) {
    ++score.detections;
    const auto note_wrong = [&](double nearest_m, double axis_deg) {
      const Eigen::Vector3d c = d.centre_Base * 1e3;
      wrong.push_back({{"rank", d.rank},
                       {"class", std::string(perception::ToString(d.posture))},
                       {"position_mm", {c.x(), c.y(), c.z()}},
                       {"nearest_pellet_mm", nearest_m * 1e3},
                       {"axis_error_deg", axis_deg},
                       {"coverage", d.coverage},
                       {"fit_rms_mm", d.fit_rms_m * 1e3}});
    };
    // The nearest pellet not yet claimed.
    int best = -1;
    double best_m = 1e9;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const double e = (truth[i].X_BasePellet.translation() - d.centre_Base).norm();
      if (!claimed[i] && e < best_m) {
        best_m = e;
        best = static_cast<int>(i);
      }
    }
    if (best < 0 || best_m > 0.5 * diameter) {
      note_wrong(best_m, 90.0);
      continue;
    }
    const twin::PelletTruth& t = truth[static_cast<std::size_t>(best)];
    claimed[static_cast<std::size_t>(best)] = true;
    const double axis_deg = AxisErrorDeg(d.axis_Base, t.X_BasePellet.linear().col(2));
    ++score.associated;
    score.bias_sum_mm += (d.centre_Base - t.X_BasePellet.translation()) * 1e3;
    score.position_errors_mm.push_back(best_m * 1e3);
    score.axis_errors_deg.push_back(axis_deg);
    ClassScore& cs = score.by_class[static_cast<std::size_t>(t.pellet_class)];
    cs.position_errors_mm.push_back(best_m * 1e3);
    cs.axis_errors_deg.push_back(axis_deg);
    if (d.coverage < kPartlySeen) {
      score.partly_seen.position_errors_mm.push_back(best_m * 1e3);
      score.partly_seen.axis_errors_deg.push_back(axis_deg);
      ++score.partly_seen.half_visible;  // here: detections counted
      score.partly_seen.found += best_m <= 0.1 * diameter && axis_deg <= 5.0;
    }
    score.class_right += d.posture == t.pellet_class;
    if (best_m <= 0.1 * diameter && axis_deg <= 5.0) {
      ++score.correct;
      ++scene_correct;
      found[static_cast<std::size_t>(best)] = true;
    } else {
      note_wrong(best_m, axis_deg);
    }
  }
  nlohmann::json missed = nlohmann::json::array();
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (truth[i].visible_fraction < 0.5 || !truth[i].inside_boat) continue;
    ++scene_visible;
    scene_found += found[i];
    ClassScore& cs = score.by_class[static_cast<std::size_t>(truth[i].pellet_class)];
    ++cs.half_visible;
    cs.found += found[i];
    if (found[i]) continue;
    // What came nearest, to tell a miss from a poor fit.
    double nearest_m = 1e9;
    double nearest_axis_deg = 0.0;
    for (const perception::Detection& d : detections) {
      const double e = (truth[i].X_BasePellet.translation() - d.centre_Base).norm();
      if (e < nearest_m) {
        nearest_m = e;
        nearest_axis_deg = AxisErrorDeg(d.axis_Base, truth[i].X_BasePellet.linear().col(2));
      }
    }
    const Eigen::Vector3d p = truth[i].X_BasePellet.translation() * 1e3;
    missed.push_back({{"id", truth[i].id},
                      {"class", std::string(twin::ToString(truth[i].pellet_class))},
                      {"visible_fraction", truth[i].visible_fraction},
                      {"position_mm", {p.x(), p.y(), p.z()}},
                      {"nearest_detection_mm", nearest_m * 1e3},
                      {"nearest_axis_error_deg", nearest_axis_deg}});
  }
  score.half_visible += scene_visible;
  score.found += scene_found;
  return {
      {"half_visible", scene_visible}, {"found", scene_found}, {"detections", detections.size()},
      {"correct", scene_correct},      {"missed", missed},     {"wrong", wrong}};
}

nlohmann::json ScoreJson(const Score& s) {
  nlohmann::json classes = nlohmann::json::object();
  for (const hw::PelletPosture c :
       {hw::PelletPosture::kStanding, hw::PelletPosture::kLying, hw::PelletPosture::kSlanted}) {
    const ClassScore& cs = s.by_class[static_cast<std::size_t>(c)];
    classes[std::string(hw::ToString(c))] = {
        {"half_visible", cs.half_visible},
        {"recall", cs.half_visible ? double(cs.found) / cs.half_visible : 0.0},
        {"associated", cs.position_errors_mm.size()},
        {"position_error_mm",
         {{"median", Percentile(cs.position_errors_mm, 0.5)},
          {"p95", Percentile(cs.position_errors_mm, 0.95)}}},
        {"axis_error_deg",
         {{"median", Percentile(cs.axis_errors_deg, 0.5)},
          {"p95", Percentile(cs.axis_errors_deg, 0.95)}}}};
  }
  const ClassScore& p = s.partly_seen;
  classes["partly_seen_detections"] = {{"coverage_below", kPartlySeen},
                                       {"detections", p.half_visible},
                                       {"correct", p.found},
                                       {"position_error_mm",
                                        {{"median", Percentile(p.position_errors_mm, 0.5)},
                                         {"p95", Percentile(p.position_errors_mm, 0.95)}}},
                                       {"axis_error_deg",
                                        {{"median", Percentile(p.axis_errors_deg, 0.5)},
                                         {"p95", Percentile(p.axis_errors_deg, 0.95)}}}};
  return {{"half_visible_pellets", s.half_visible},
          {"detections", s.detections},
          {"recall", s.Recall()},
          {"precision", s.Precision()},
          {"position_error_mm",
           {{"median", Percentile(s.position_errors_mm, 0.5)},
            {"p95", Percentile(s.position_errors_mm, 0.95)}}},
          {"axis_error_deg",
           {{"median", Percentile(s.axis_errors_deg, 0.5)},
            {"p95", Percentile(s.axis_errors_deg, 0.95)}}},
          {"position_bias_mm", {s.BiasMm().x(), s.BiasMm().y(), s.BiasMm().z()}},
          {"class_accuracy", s.ClassAccuracy()},
          {"by_class", classes}};
}

ClearingTally TallyClearing(const std::vector<twin::PelletTruth>& truth,
                            const std::vector<twin::Collision>& collisions) {
  ClearingTally t;
  for (const twin::PelletTruth& p : truth) {
    switch (p.location) {
      case twin::PelletLocation::kCollector:
        ++t.in_collector;
        break;
      case twin::PelletLocation::kBoat:
      case twin::PelletLocation::kHeld:
        ++t.in_boat;
        break;
      case twin::PelletLocation::kTube:
        ++t.in_tube;
        break;
      case twin::PelletLocation::kMouth:
        ++t.at_mouth;
        break;
      case twin::PelletLocation::kLost: {
        ++t.lost;
        const Eigen::Vector3d c = p.X_BasePellet.translation() * 1e3;
        t.lost_pellets.push_back({{"id", p.id}, {"position_mm", {c.x(), c.y(), c.z()}}});
        break;
      }
    }
  }
  for (const twin::Collision& c : collisions) {
    if (!twin::TouchesFixedCell(c)) {
      ++t.pellet_contacts;
      continue;
    }
    ++t.collisions;
    t.collision_list.push_back({{"time_s", c.time_s},
                                {"robot_geom", c.robot_geom},
                                {"other_geom", c.other_geom},
                                {"penetration_mm", c.penetration_m * 1e3}});
  }
  return t;
}

}  // namespace binpick::control::internal
