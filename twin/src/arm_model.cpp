#include <array>
#include <cstdio>
#include <string_view>

#include <mujoco/mujoco.h>
#include <tinyxml2.h>

#include <binpick/hw/errors.hpp>
#include <binpick/twin/arm_model.hpp>

#include "arm_as_built.hpp"
#include "mujoco_util.hpp"

#ifndef BINPICK_SCENES_DIR
#define BINPICK_SCENES_DIR "scenes"
#endif

namespace binpick::twin {

namespace internal {

namespace {

tinyxml2::XMLElement* FindElement(tinyxml2::XMLElement& root, std::string_view tag,
                                  std::string_view name) {
  for (tinyxml2::XMLElement* e = root.FirstChildElement(); e; e = e->NextSiblingElement()) {
    const char* n = e->Attribute("name");
    if (e->Name() == tag && n && name == n) return e;
    if (tinyxml2::XMLElement* found = FindElement(*e, tag, name)) return found;
  }
  return nullptr;
}

std::string Numbers(const double* v, int n) {
  std::string text;
  char one[40];
  for (int i = 0; i < n; ++i) {
    std::snprintf(one, sizeof one, "%s%.17g", i ? " " : "", v[i]);
    text += one;
  }
  return text;
}

// A body's pose from its pos and euler (intrinsic x-y-z, degrees: the arm file's compiler
// settings, which cell_mjcf.cpp insists on) or quat attributes.
hw::Pose BodyPose(const tinyxml2::XMLElement& body, const std::string& where) {
  const char* name = body.Attribute("name");
  const std::string what = where + ": body '" + (name ? name : "?") + "'";
  for (const char* a : {"axisangle", "xyaxes", "zaxis"}) {
    if (body.Attribute(a)) {
      throw Error(what + " gives its orientation as " + a +
                  "; the arm as built needs euler or quat there");
    }
  }
  double p[3] = {0, 0, 0};
  if (const char* pos = body.Attribute("pos")) {
    if (std::sscanf(pos, "%lf %lf %lf", &p[0], &p[1], &p[2]) != 3)
      throw Error(what + ": pos '" + pos + "' is not three numbers");
  }
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (const char* euler = body.Attribute("euler")) {
    double e[3];
    if (std::sscanf(euler, "%lf %lf %lf", &e[0], &e[1], &e[2]) != 3)
      throw Error(what + ": euler '" + euler + "' is not three numbers");
    R = (Eigen::AngleAxisd(hw::DegToRad(e[0]), Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(hw::DegToRad(e[1]), Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(hw::DegToRad(e[2]), Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
  } else if (const char* quat = body.Attribute("quat")) {
    double q[4];
    if (std::sscanf(quat, "%lf %lf %lf %lf", &q[0], &q[1], &q[2], &q[3]) != 4)
      throw Error(what + ": quat '" + quat + "' is not four numbers");
    R = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  }
  return hw::MakePose(Eigen::Vector3d(p[0], p[1], p[2]), R);
}

void SetBodyPose(tinyxml2::XMLElement& body, const hw::Pose& X) {
  body.DeleteAttribute("euler");
  const Eigen::Quaterniond q(X.linear());
  const double quat[4] = {q.w(), q.x(), q.y(), q.z()};
  body.SetAttribute("pos", Numbers(X.translation().data(), 3).c_str());
  body.SetAttribute("quat", Numbers(quat, 4).c_str());
}

}  // namespace

void ApplyArmAsBuilt(tinyxml2::XMLElement& root, const hw::RobotAsBuilt& as_built,
                     const std::string& where) {
  tinyxml2::XMLElement* base = FindElement(root, "body", "kr5_base");
  if (!base) throw Error(where + ": no body named 'kr5_base'");
  SetBodyPose(*base, as_built.X_BaseRealBase * BodyPose(*base, where));
  for (int i = 0; i < hw::kNumJoints; ++i) {
    const std::string joint = "A" + std::to_string(i + 1);
    tinyxml2::XMLElement* j = FindElement(*base, "joint", joint);
    tinyxml2::XMLElement* body = j ? j->Parent()->ToElement() : nullptr;
    if (!body) throw Error(where + ": no joint named '" + joint + "' in a body");
    const char* axis = j->Attribute("axis");
    if (axis && std::string_view(axis) != "0 0 1") {
      throw Error(where + ": joint " + joint + " turns about '" + axis +
                  "'; the arm as built needs every joint about its body's z");
    }
    hw::Pose X = BodyPose(*body, where);
    X.translation() += as_built.joint_origin_errors_m[static_cast<std::size_t>(i)];
    X.linear() =
        X.linear() * Eigen::AngleAxisd(as_built.joint_offsets_rad[i], Eigen::Vector3d::UnitZ())
                         .toRotationMatrix();
    SetBodyPose(*body, X);
  }
}

}  // namespace internal

struct ArmModel::Impl {
  internal::ModelPtr model;
  internal::DataPtr data;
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
  Find(mjcf);
}

ArmModel::ArmModel(const std::filesystem::path& mjcf, const hw::RobotAsBuilt& as_built)
    : impl_(std::make_unique<Impl>()) {
  const std::string where = "twin: arm model '" + mjcf.string() + "'";
  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(mjcf.c_str()) != tinyxml2::XML_SUCCESS) {
    throw Error(where + ": " + (doc.ErrorStr() ? doc.ErrorStr() : "cannot be read"));
  }
  tinyxml2::XMLElement* root = doc.FirstChildElement("mujoco");
  if (!root) throw Error(where + ": no <mujoco> root element");
  internal::ApplyArmAsBuilt(*root, as_built, where);
  tinyxml2::XMLPrinter printer;
  doc.Print(&printer);
  impl_->model = internal::LoadMjcfText(printer.CStr(), "arm as built");
  Find(mjcf);
}

void ArmModel::Find(const std::filesystem::path& mjcf) {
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
  need(mjOBJ_BODY, "kr5_base", "body");  // the arm's base (FlangePose is in the model's world)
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
  const int s = impl_->flange_site;
  // The model's world is the cell's base frame; an arm as built has its real base in it.
  return internal::PoseFrom(d->site_xpos + 3 * s, d->site_xmat + 9 * s);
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
