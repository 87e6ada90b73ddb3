#include <array>

#include <mujoco/mujoco.h>

#include <binpick/hw/errors.hpp>
#include <binpick/twin/arm_model.hpp>

#include "mujoco_util.hpp"

#ifndef BINPICK_SCENES_DIR
#define BINPICK_SCENES_DIR "scenes"
#endif

namespace binpick::twin {

struct ArmModel::Impl {
  internal::ModelPtr model;
  internal::DataPtr data;
  int base_body = -1;
  int flange_site = -1;
  std::array<int, hw::kNumJoints> qpos_address{};
  std::array<int, hw::kNumJoints> joint_id{};
};

ArmModel::ArmModel(const std::filesystem::path& mjcf) : impl_(std::make_unique<Impl>()) {
  internal::RouteMujocoMessages();
  std::array<char, 1024> error{};
  impl_->model.reset(
      mj_loadXML(mjcf.c_str(), nullptr, error.data(), static_cast<int>(error.size())));
  if (!impl_->model) {
    throw Error("twin: cannot load arm model '" + mjcf.string() + "': " + error.data());
  }
  mjModel* m = impl_->model.get();
  impl_->data.reset(mj_makeData(m));
  auto need = [&](int type, const char* name, const char* what) {
    const int id = mj_name2id(m, type, name);
    if (id < 0) {
      throw Error("twin: arm model '" + mjcf.string() + "' has no " + what + " named '" + name +
                  "'");
    }
    return id;
  };
  impl_->base_body = need(mjOBJ_BODY, "kr5_base", "body");
  impl_->flange_site = need(mjOBJ_SITE, "flange", "site");
  for (int i = 0; i < hw::kNumJoints; ++i) {
    const std::string name = "A" + std::to_string(i + 1);
    const int id = need(mjOBJ_JOINT, name.c_str(), "joint");
    if (m->jnt_type[id] != mjJNT_HINGE) {
      throw Error("twin: arm model '" + mjcf.string() + "': joint " + name + " is not a hinge");
    }
    impl_->joint_id[static_cast<std::size_t>(i)] = id;
    impl_->qpos_address[static_cast<std::size_t>(i)] = m->jnt_qposadr[id];
  }
}

ArmModel::~ArmModel() = default;
ArmModel::ArmModel(ArmModel&&) noexcept = default;
ArmModel& ArmModel::operator=(ArmModel&&) noexcept = default;

hw::Pose ArmModel::FlangePose(const hw::Joints& q) {
  mjModel* m = impl_->model.get();
  mjData* d = impl_->data.get();
  for (int i = 0; i < hw::kNumJoints; ++i) {
    d->qpos[impl_->qpos_address[static_cast<std::size_t>(i)]] = q[i];
  }
  mj_kinematics(m, d);
  const int b = impl_->base_body;
  const int s = impl_->flange_site;
  const hw::Pose X_WorldBase = internal::PoseFrom(d->xpos + 3 * b, d->xmat + 9 * b);
  const hw::Pose X_WorldFlange = internal::PoseFrom(d->site_xpos + 3 * s, d->site_xmat + 9 * s);
  return X_WorldBase.inverse() * X_WorldFlange;
}

hw::JointLimits ArmModel::Limits() const {
  hw::JointLimits limits = hw::JointLimits::Kr5Arc();
  const mjModel* m = impl_->model.get();
  for (int i = 0; i < hw::kNumJoints; ++i) {
    const int id = impl_->joint_id[static_cast<std::size_t>(i)];
    if (m->jnt_limited[id]) {
      limits.min[i] = m->jnt_range[2 * id];  // radians after compilation
      limits.max[i] = m->jnt_range[2 * id + 1];
    }
  }
  return limits;
}

int ArmModel::WarningCount() const {
  int count = 0;
  for (int i = 0; i < mjNWARNING; ++i) count += impl_->data->warning[i].number;
  return count;
}

std::filesystem::path ArmModel::DefaultModelPath() {
  return std::filesystem::path(BINPICK_SCENES_DIR) / "kr5_arc.xml";
}

}  // namespace binpick::twin
