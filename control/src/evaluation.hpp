// Evaluation against the twin's ground truth: perception scored over scenes (REFERENCE.md's
// metrics: recall of the half-visible pellets, precision, pose errors, class accuracy) and a
// clearing tallied (where every pellet ended, what the arm touched). Used by eval-perception and
// clear on the twin, and by the tests directly. Twin builds only.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <binpick/perception/detect.hpp>
#include <binpick/twin/cell_world.hpp>

namespace binpick::control::internal {

// The metrics of REFERENCE.md, accumulated over scenes, and by the true class of the pellets.
struct ClassScore {
  int half_visible = 0;
  int found = 0;
  std::vector<double> position_errors_mm;  // detections associated with pellets of the class
  std::vector<double> axis_errors_deg;
};

struct Score {
  int half_visible = 0;
  int found = 0;
  int detections = 0;
  int correct = 0;
  int class_right = 0;
  int associated = 0;
  std::vector<double> position_errors_mm;
  std::vector<double> axis_errors_deg;
  // The mean of (detected - true) centre over the associated detections, mm: a bias of the
  // sensors' calibration shows here, scatter does not.
  Eigen::Vector3d bias_sum_mm = Eigen::Vector3d::Zero();
  std::array<ClassScore, 3> by_class;  // indexed by hw::PelletPosture
  ClassScore partly_seen;              // detections whose patch covers under kPartlySeen

  double Recall() const { return half_visible ? double(found) / half_visible : 0.0; }
  double Precision() const { return detections ? double(correct) / detections : 0.0; }
  double ClassAccuracy() const { return associated ? double(class_right) / associated : 0.0; }
  Eigen::Vector3d BiasMm() const {
    return associated ? Eigen::Vector3d(bias_sum_mm / associated) : Eigen::Vector3d::Zero();
  }
};

// A patch covering less than this of its surface is partly seen: where the image has most to add.
constexpr double kPartlySeen = 0.7;

/// The angle between two axes, either end (deg).
double AxisErrorDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b);
/// The q-quantile (0..1) of v, interpolated; NaN when v is empty.
double Percentile(std::vector<double> v, double q);
/// Scores one scene's detections against its truth into `score`; returns the scene's record
/// (its misses and wrong detections listed).
nlohmann::json ScoreScene(const std::vector<perception::Detection>& detections,
                          const std::vector<twin::PelletTruth>& truth, double diameter,
                          Score& score);
/// The accumulated score as eval_perception.json gives it.
nlohmann::json ScoreJson(const Score& s);

/// Where the pellets of a clearing ended and what the arm touched.
struct ClearingTally {
  int in_collector = 0;
  int in_boat = 0;  // in the boat or still held
  int in_tube = 0;
  int at_mouth = 0;  // on the tube's mouth or jammed in it
  int lost = 0;
  nlohmann::json lost_pellets = nlohmann::json::array();    // id, position_mm
  int collisions = 0;                                       // with the fixed cell
  int pellet_contacts = 0;                                  // the tool brushing pellets
  nlohmann::json collision_list = nlohmann::json::array();  // the fixed cell's
};
ClearingTally TallyClearing(const std::vector<twin::PelletTruth>& truth,
                            const std::vector<twin::Collision>& collisions);

}  // namespace binpick::control::internal
