// The joint-space dynamics D, C, G and the frame placements of the Pinocchio -> CasADi
// bridge: a translation unit of its own, compiled in parallel with pinocchio_bridge.cpp (see pinocchio_bridge.hpp).
#include "pinocchio_bridge.hpp"

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace cable_robot {

void dynamics_terms(const ADModel& model, ADData& data, const ConfigVector& q, const TangentVector& v,
                    casadi::SX& D, casadi::SX& nle, casadi::SX& G) {
  pinocchio::crba(model, data, q);
  data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
  D = to_sx(data.M);
  pinocchio::nonLinearEffects(model, data, q, v);
  nle = to_sx(data.nle);
  pinocchio::computeGeneralizedGravity(model, data, q);
  G = to_sx(data.g);
}

void frame_placements(const ADModel& model, ADData& data, const ConfigVector& q, pinocchio::FrameIndex base,
                      const std::vector<pinocchio::FrameIndex>& frames, casadi::SX& P, casadi::SX& Rs) {
  pinocchio::framesForwardKinematics(model, data, q);
  const pinocchio::SE3Tpl<ADScalar> base_inv = data.oMf[base].inverse();
  P = casadi::SX::zeros(3, frames.size());
  Rs = casadi::SX::zeros(3, 3 * frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const pinocchio::SE3Tpl<ADScalar> bMf = base_inv * data.oMf[frames[k]];
    for (int i = 0; i < 3; ++i) {
      P(i, k) = bMf.translation()[i];
      for (int j = 0; j < 3; ++j) Rs(i, 3 * k + j) = bMf.rotation()(i, j);
    }
  }
}

}  // namespace cable_robot
