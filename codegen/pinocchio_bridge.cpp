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
// The algorithms on the casadi::SX model (D, C, G, frame placements) are in
// pinocchio_bridge_dynamics.cpp, a second translation unit compiled beside this one (about
// 26 s and 20 s at -O1 against 45 s for the two in one file); pinocchio_bridge.hpp holds
// what both share.
#include "pinocchio_bridge.hpp"

#include <pinocchio/parsers/urdf.hpp>

#include <exception>
#include <iostream>
#include <string>
#include <vector>



namespace {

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

    using cable_robot::ADData;
    using cable_robot::ADModel;
    using cable_robot::ADScalar;
    using cable_robot::ConfigVector;
    using cable_robot::TangentVector;
    using cable_robot::to_sx;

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

    casadi::SX D, nle, G;
    cable_robot::dynamics_terms(ad_model, ad_data, q, v, D, nle, G);

    std::vector<pinocchio::FrameIndex> frame_ids;
    for (const std::string& name : frames) frame_ids.push_back(frame_id(model, name));
    casadi::SX P, Rs;
    cable_robot::frame_placements(ad_model, ad_data, q, frame_id(model, base), frame_ids, P, Rs);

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
