// Pinocchio -> CasADi bridge (docs/model.md sections 1, 2; paper Eq. 1).
//
// Usage: pinocchio_bridge <model.urdf> <out.casadi> <base_frame> <payload_frame> <frame>...
//
// Loads the URDF with Pinocchio, copies it into a model of the joint types a platform
// chain uses (cable_robot::CableJointCollectionTpl), casts that to casadi::SX, makes the inertia of the
// platform body (the joint that carries <payload_frame>) symbolic, attaches a point
// payload of symbolic mass m_p at a symbolic offset in that body, and saves one
// casadi::Function "pinocchio_dynamics" with
//   inputs  q [nq], v [nv], m_p [1],
//           inertia [10]        the platform body's mass, centre of mass and rotational
//                               inertia about it, in its joint frame:
//                               (m, cx, cy, cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz),
//           payload_offset [3]  the payload's position in that body's joint frame
//   outputs D [nv x nv]   joint-space inertia (crba, symmetrised),
//           nle [nv]      C(q, v) v + G(q)     (nonLinearEffects),
//           G [nv]        G(q)                 (computeGeneralizedGravity),
//           frame_positions [3 x nf]   origin of each <frame> in <base_frame>,
//           frame_rotations [3 x 3 nf] rotation of each <frame> in <base_frame>.
// Errors go to stderr with exit status 2 (bad arguments) or 3 (model error, including a
// joint type outside the collection).
//
// Data asks the variant for a mimic joint, which the collection leaves out: a relaxed get
// answers "none" instead of a compile error.
#define BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT
#include <pinocchio/autodiff/casadi.hpp>
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <casadi/casadi.hpp>

#include <exception>
#include <iostream>
#include <string>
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

}  // namespace cable_robot

namespace {

template <typename Derived>
casadi::SX to_sx(const Eigen::MatrixBase<Derived>& m) {
  casadi::SX out = casadi::SX::zeros(m.rows(), m.cols());
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j) out(i, j) = m(i, j);
  return out;
}

pinocchio::FrameIndex frame_id(const pinocchio::Model& model, const std::string& name) {
  if (!model.existFrame(name)) throw std::runtime_error("frame '" + name + "' not found in the model");
  return model.getFrameId(name);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::cerr << "usage: " << argv[0]
              << " <model.urdf> <out.casadi> <base_frame> <payload_frame> <frame>...\n";
    return 2;
  }
  try {
    const std::string urdf = argv[1], out = argv[2], base = argv[3], payload = argv[4];
    std::vector<std::string> frames(argv + 5, argv + argc);

    pinocchio::Model model;
    pinocchio::urdf::buildModel(urdf, model);

    typedef casadi::SX ADScalar;
    typedef pinocchio::ModelTpl<ADScalar, 0, cable_robot::CableJointCollectionTpl> ADModel;
    typedef ADModel::Data ADData;
    typedef ADModel::ConfigVectorType ConfigVector;
    typedef ADModel::TangentVectorType TangentVector;

    typedef pinocchio::ModelTpl<double, 0, cable_robot::CableJointCollectionTpl> ChainModel;
    for (pinocchio::JointIndex i = 1; i < static_cast<pinocchio::JointIndex>(model.njoints); ++i) {
      try {
        ChainModel::JointModel joint;
        joint = model.joints[i];  // std::invalid_argument for a type outside the collection
      } catch (const std::invalid_argument&) {
        throw std::runtime_error("joint '" + model.names[i] + "' is a " + model.joints[i].shortname() +
                                 "; the platform chain may hold revolute and prismatic joints only "
                                 "(docs/model.md section 1)");
      }
    }
    ChainModel chain;
    chain = model;
    ADModel ad_model = chain.cast<ADScalar>();

    // The platform body's inertia as 10 symbols, and a point payload of symbolic mass m_p
    // at a symbolic offset (docs/model.md section 2): robots of one topology share the code.
    casadi::SX m_p = casadi::SX::sym("m_p");
    casadi::SX pi_sx = casadi::SX::sym("inertia", 10);
    casadi::SX off_sx = casadi::SX::sym("payload_offset", 3);
    const pinocchio::FrameIndex pid = frame_id(model, payload);
    const pinocchio::Frame& pf = model.frames[pid];
    typedef pinocchio::InertiaTpl<ADScalar> ADInertia;
    ADInertia::Vector3 com, off;
    for (int i = 0; i < 3; ++i) {
      com[i] = pi_sx(1 + i);
      off[i] = off_sx(i);
    }
    ADInertia::Matrix3 Ic;
    const int idx[3][3] = {{4, 5, 7}, {5, 6, 8}, {7, 8, 9}};  // xx xy yy xz yz zz
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) Ic(i, j) = pi_sx(idx[i][j]);
    ad_model.inertias[pf.parentJoint] = ADInertia(ADScalar(pi_sx(0)), com, ADInertia::Symmetric3(Ic));
    ad_model.inertias[pf.parentJoint] += pinocchio::InertiaTpl<ADScalar>(
        ADScalar(m_p), off, pinocchio::InertiaTpl<ADScalar>::Matrix3::Zero());

    ADData ad_data(ad_model);
    casadi::SX q_sx = casadi::SX::sym("q", model.nq);
    casadi::SX v_sx = casadi::SX::sym("v", model.nv);
    ConfigVector q(model.nq);
    TangentVector v(model.nv);
    for (int i = 0; i < model.nq; ++i) q[i] = q_sx(i);
    for (int i = 0; i < model.nv; ++i) v[i] = v_sx(i);

    pinocchio::crba(ad_model, ad_data, q);
    ad_data.M.triangularView<Eigen::StrictlyLower>() =
        ad_data.M.transpose().triangularView<Eigen::StrictlyLower>();
    casadi::SX D = to_sx(ad_data.M);
    pinocchio::nonLinearEffects(ad_model, ad_data, q, v);
    casadi::SX nle = to_sx(ad_data.nle);
    pinocchio::computeGeneralizedGravity(ad_model, ad_data, q);
    casadi::SX G = to_sx(ad_data.g);

    pinocchio::framesForwardKinematics(ad_model, ad_data, q);
    const pinocchio::SE3Tpl<ADScalar> base_inv = ad_data.oMf[frame_id(model, base)].inverse();
    casadi::SX P = casadi::SX::zeros(3, frames.size());
    casadi::SX Rs = casadi::SX::zeros(3, 3 * frames.size());
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const pinocchio::SE3Tpl<ADScalar> bMf = base_inv * ad_data.oMf[frame_id(model, frames[k])];
      for (int i = 0; i < 3; ++i) {
        P(i, k) = bMf.translation()[i];
        for (int j = 0; j < 3; ++j) Rs(i, 3 * k + j) = bMf.rotation()(i, j);
      }
    }

    casadi::Function f("pinocchio_dynamics", {q_sx, v_sx, m_p, pi_sx, off_sx}, {D, nle, G, P, Rs},
                       {"q", "v", "m_p", "inertia", "payload_offset"},
                       {"D", "nle", "G", "frame_positions", "frame_rotations"});
    f.save(out);
  } catch (const std::exception& e) {
    std::cerr << "pinocchio_bridge: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
