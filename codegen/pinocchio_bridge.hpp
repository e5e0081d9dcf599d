// Types shared by the two translation units of the Pinocchio -> CasADi bridge
// (pinocchio_bridge.cpp: main, the URDF and the models; pinocchio_bridge_dynamics.cpp: D,
// C, G and the frame placements). They compile in parallel (codegen/dynamics.py, bridge_spec).
#pragma once

// Data asks the variant for a mimic joint, which the collection leaves out: a relaxed get
// answers "none" instead of a compile error.
#define BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT
#include <pinocchio/autodiff/casadi.hpp>
#include <pinocchio/multibody.hpp>

#include <casadi/casadi.hpp>

#include <vector>

namespace cable_robot {

// The joint types a cable robot's platform chain is built from: revolute and prismatic,
// about a coordinate axis or any other (what Pinocchio's URDF parser makes of `revolute`
// and `prismatic` joints; cable_robot/urdf_model.py admits no others). Instantiating the
// algorithms for these 8 types instead of Pinocchio's 25 (composite, mimic, spherical,
// free-flyer, continuous, helical, ...) cuts this file's compile from about 140 s to 40 s
// on 2 cores. Any other joint type ends the bridge with exit 3.
template <typename _Scalar, int _Options>
struct CableJointCollectionTpl {
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;

  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pinocchio::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pinocchio::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  typedef boost::variant<JointModelRX, JointModelRY, JointModelRZ, JointModelRevoluteUnaligned, JointModelPX,
                         JointModelPY, JointModelPZ, JointModelPrismaticUnaligned>
      JointModelVariant;

  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pinocchio::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pinocchio::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef boost::variant<JointDataRX, JointDataRY, JointDataRZ, JointDataRevoluteUnaligned, JointDataPX,
                         JointDataPY, JointDataPZ, JointDataPrismaticUnaligned>
      JointDataVariant;
};

typedef casadi::SX ADScalar;
typedef pinocchio::ModelTpl<ADScalar, 0, CableJointCollectionTpl> ADModel;
typedef ADModel::Data ADData;
typedef ADModel::ConfigVectorType ConfigVector;
typedef ADModel::TangentVectorType TangentVector;

// An Eigen matrix of SX entries as one SX matrix.
template <typename Derived>
casadi::SX to_sx(const Eigen::MatrixBase<Derived>& m) {
  casadi::SX out = casadi::SX::zeros(m.rows(), m.cols());
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) out(i, j) = m(i, j);
  return out;
}

// D(q) (crba, symmetrised), nle = C(q, v) v + G(q) (nonLinearEffects) and G(q)
// (computeGeneralizedGravity), in pinocchio_bridge_dynamics.cpp.
void dynamics_terms(const ADModel& model, ADData& data, const ConfigVector& q, const TangentVector& v,
                    casadi::SX& D, casadi::SX& nle, casadi::SX& G);

// The origin P (3 x nf) and rotation Rs (3 x 3 nf) of each frame in the base frame
// (framesForwardKinematics), in pinocchio_bridge_dynamics.cpp.
void frame_placements(const ADModel& model, ADData& data, const ConfigVector& q, pinocchio::FrameIndex base,
                      const std::vector<pinocchio::FrameIndex>& frames, casadi::SX& P, casadi::SX& Rs);

}  // namespace cable_robot

