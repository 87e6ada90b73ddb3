#include <Eigen/Geometry>

#include <binpick/hw/tool.hpp>

namespace binpick::hw {

std::vector<ToolSolid> ToolSolids(const CellConfig& config) {
  const Calibration& cal = config.calibration;
  const GripperConfig& grip = config.gripper;
  std::vector<ToolSolid> solids;
  using Kind = ToolSolid::Kind;
  solids.push_back({"tool_plate", Kind::kCylinder, MakePose(Eigen::Vector3d(0, 0, 0.005)),
                    Eigen::Vector3d(0.04, 0.04, 0.005)});
  // The rod: from the plate's face to the cup's top, along the TCP's axis.
  const Eigen::Vector3d tcp = cal.X_FlangeTcp.translation();
  const Eigen::Vector3d axis = cal.X_FlangeTcp.linear().col(2);
  const Eigen::Vector3d rod_start(0, 0, 0.010);
  const Eigen::Vector3d rod_end = tcp - kCupLength_m * axis;
  const double rod_length = (rod_end - rod_start).norm();
  if (rod_length > 1e-3) {
    const Eigen::Matrix3d R =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), rod_end - rod_start)
            .toRotationMatrix();
    solids.push_back(
        {"tool_rod", Kind::kCylinder, MakePose(0.5 * (rod_start + rod_end), R),
         Eigen::Vector3d(grip.rod_diameter_m / 2, grip.rod_diameter_m / 2, rod_length / 2)});
  }
  solids.push_back(
      {"tool_cup", Kind::kCylinder,
       cal.X_FlangeTcp * MakePose(Eigen::Vector3d(0, 0, -kCupLength_m / 2)),
       Eigen::Vector3d(grip.cup_diameter_m / 2, grip.cup_diameter_m / 2, kCupLength_m / 2)});
  solids.push_back({"scanner_housing", Kind::kBox,
                    cal.X_FlangeScanner * MakePose(Eigen::Vector3d(0, 0, -0.0425)),
                    Eigen::Vector3d(0.0165, 0.048, 0.0425)});
  solids.push_back({"camera_housing", Kind::kBox,
                    cal.X_FlangeCamera * MakePose(Eigen::Vector3d(0, 0, -0.035)),
                    Eigen::Vector3d(0.0145, 0.0145, 0.035)});
  return solids;
}

}  // namespace binpick::hw
