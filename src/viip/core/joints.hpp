// The pinocchio joint types viip's compiled extensions rebuild a model from (the core,
// src/viip/core/_core.cpp, and the base estimator's twin, src/viip/estimation/_estimator.cpp),
// by pinocchio's own type names, as viip.model.kinematics.joint_spec hands them over: one list
// and one constructor for both (each reports the list as joint_types()).
#pragma once

#include <pinocchio/multibody.hpp>

#include <stdexcept>
#include <string>
#include <vector>

namespace viip {

const std::vector<std::string> kJointTypes = {"JointModelFreeFlyer", "JointModelRX", "JointModelRY", "JointModelRZ",
                                              "JointModelRevoluteUnaligned", "JointModelPX", "JointModelPY",
                                              "JointModelPZ"};

// Add a joint of pinocchio type ``type`` (axis: the unaligned revolute's) under ``parent``;
// a type not in kJointTypes is an invalid_argument naming ``who`` (the extension).
inline pinocchio::JointIndex add_joint(pinocchio::Model& model, pinocchio::JointIndex parent, const std::string& type,
                                       const Eigen::Vector3d& axis, const pinocchio::SE3& M, const std::string& name,
                                       const char* who) {
  namespace pin = pinocchio;
  if (type == "JointModelFreeFlyer") return model.addJoint(parent, pin::JointModelFreeFlyer(), M, name);
  if (type == "JointModelRX") return model.addJoint(parent, pin::JointModelRX(), M, name);
  if (type == "JointModelRY") return model.addJoint(parent, pin::JointModelRY(), M, name);
  if (type == "JointModelRZ") return model.addJoint(parent, pin::JointModelRZ(), M, name);
  if (type == "JointModelRevoluteUnaligned") return model.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), M, name);
  if (type == "JointModelPX") return model.addJoint(parent, pin::JointModelPX(), M, name);
  if (type == "JointModelPY") return model.addJoint(parent, pin::JointModelPY(), M, name);
  if (type == "JointModelPZ") return model.addJoint(parent, pin::JointModelPZ(), M, name);
  throw std::invalid_argument("joint type " + type + " is not rebuilt by the " + who);
}

}  // namespace viip
