// Pinocchio -> CasADi bridge (docs/model.md sections 1, 2; paper Eq. 1).
//
// Usage: pinocchio_bridge <model.urdf> <out.casadi> <base_frame> <payload_frame> <frame>...
//
// Loads the URDF with Pinocchio, casts the model to casadi::SX, attaches a point
// payload of symbolic mass m_p at <payload_frame>, and saves one casadi::Function
// "pinocchio_dynamics" with
//   inputs  q [nq], v [nv], m_p [1]
//   outputs D [nv x nv]   joint-space inertia (crba, symmetrised),
//           nle [nv]      C(q, v) v + G(q)     (nonLinearEffects),
//           G [nv]        G(q)                 (computeGeneralizedGravity),
//           frame_positions [3 x nf]   origin of each <frame> in <base_frame>,
//           frame_rotations [3 x 3 nf] rotation of each <frame> in <base_frame>.
// Errors go to stderr with exit status 2 (bad arguments) or 3 (model error).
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
    typedef pinocchio::ModelTpl<ADScalar> ADModel;
    typedef ADModel::Data ADData;
    typedef ADModel::ConfigVectorType ConfigVector;
    typedef ADModel::TangentVectorType TangentVector;

    ADModel ad_model = model.cast<ADScalar>();

    // Point payload of symbolic mass m_p at the payload frame (docs/model.md section 2).
    casadi::SX m_p = casadi::SX::sym("m_p");
    const pinocchio::FrameIndex pid = frame_id(model, payload);
    const pinocchio::Frame& pf = model.frames[pid];
    pinocchio::InertiaTpl<ADScalar> payload_inertia(
        ADScalar(m_p), pf.placement.translation().cast<ADScalar>(),
        pinocchio::InertiaTpl<ADScalar>::Matrix3::Zero());
    ad_model.inertias[pf.parentJoint] += payload_inertia;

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

    casadi::Function f("pinocchio_dynamics", {q_sx, v_sx, m_p}, {D, nle, G, P, Rs},
                       {"q", "v", "m_p"}, {"D", "nle", "G", "frame_positions", "frame_rotations"});
    f.save(out);
  } catch (const std::exception& e) {
    std::cerr << "pinocchio_bridge: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
