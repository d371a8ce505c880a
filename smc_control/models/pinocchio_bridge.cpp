// Pinocchio's forward and inverse dynamics behind a C interface, for the compiled loop.
//
// The compiled closed loop (numba) cannot call Pinocchio's C++ templates, and
// the Python bindings cost more per call than ABA itself on a small arm.
// This file gives the loop plain C functions on a copy of a model that Python
// built: its joints (kind, axis, parent, placement), inertias, gravity and
// armature, the numbers ABA and RNEA read, copied exactly.  ABA and RNEA are
// the library's own instantiations (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION:
// the code its Python bindings call), which is why both loops agree bit for
// bit.  Built by smc_control/models/pinocchio_bridge.py, which packs the model.

#include <cstdint>
#include <string>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>

namespace
{
struct Arm
{
  pinocchio::Model model;
  pinocchio::Data data;
};

typedef Eigen::Map<const Eigen::VectorXd> Input;
typedef Eigen::Map<Eigen::VectorXd> Output;
typedef Eigen::Ref<const Eigen::VectorXd> Argument;
}  // namespace

extern "C" {

// The joint kinds of a packed model, in the order smc_control/models/pinocchio_bridge.py
// names them.
enum Kind {RX, RY, RZ, REVOLUTE, PX, PY, PZ, PRISMATIC};

// Return a new arm of n joints, or 0 if it cannot be built.  Joint i: its kind and its
// parent (0: the universe), axes[3 i] (the unaligned kinds), placements[12 i] (the rotation,
// row by row, then the translation), inertias[10 i] (the mass, the centre of mass, then the
// rotational inertia as Pinocchio stores it: xx, xy, yy, xz, yz, zz); then the gravity
// (linear, angular) and the armature of each joint.
std::intptr_t smc_arm_new(
  int n, const int * kinds, const int * parents, const double * axes,
  const double * placements, const double * inertias, const double * gravity,
  const double * armature)
{
  typedef Eigen::Map<const Eigen::Vector3d> Vector;
  typedef Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> Rotation;
  try {
    Arm * arm = new Arm();
    pinocchio::Model & model = arm->model;
    for (int i = 0; i < n; ++i) {
      const Vector axis(axes + 3 * i);
      pinocchio::JointModel joint;
      switch (kinds[i]) {
        case RX: joint = pinocchio::JointModelRX(); break;
        case RY: joint = pinocchio::JointModelRY(); break;
        case RZ: joint = pinocchio::JointModelRZ(); break;
        case REVOLUTE: joint = pinocchio::JointModelRevoluteUnaligned(axis); break;
        case PX: joint = pinocchio::JointModelPX(); break;
        case PY: joint = pinocchio::JointModelPY(); break;
        case PZ: joint = pinocchio::JointModelPZ(); break;
        case PRISMATIC: joint = pinocchio::JointModelPrismaticUnaligned(axis); break;
        default: delete arm; return 0;
      }
      const double * placement = placements + 12 * i;
      const pinocchio::SE3 frame(Rotation(placement), Vector(placement + 9));
      const pinocchio::JointIndex id =
        model.addJoint(parents[i], joint, frame, "joint" + std::to_string(i + 1));
      const double * y = inertias + 10 * i;
      model.inertias[id] = pinocchio::Inertia(
        y[0], Eigen::Vector3d(y[1], y[2], y[3]),
        pinocchio::Symmetric3(y[4], y[5], y[6], y[7], y[8], y[9]));
    }
    model.gravity = pinocchio::Motion(Vector(gravity), Vector(gravity + 3));
    model.armature = Input(armature, model.nv);
    arm->data = pinocchio::Data(model);
    return reinterpret_cast<std::intptr_t>(arm);
  } catch (...) {
    return 0;
  }
}

void smc_arm_free(std::intptr_t arm) {delete reinterpret_cast<Arm *>(arm);}

int smc_arm_nv(std::intptr_t arm) {return reinterpret_cast<Arm *>(arm)->model.nv;}

// out = ABA(q, v, tau): the joint accelerations (out may be tau).
void smc_arm_aba(
  std::intptr_t handle, const double * q, const double * v, const double * tau, double * out)
{
  Arm & arm = *reinterpret_cast<Arm *>(handle);
  const int n = arm.model.nv;
  const Argument qs = Input(q, n), vs = Input(v, n), taus = Input(tau, n);
  Output(out, n) = pinocchio::aba(arm.model, arm.data, qs, vs, taus, pinocchio::Convention::LOCAL);
}

// out = RNEA(q, v, a) = M(q) a + C(q, v) v + g(q) (out may be a).
void smc_arm_rnea(
  std::intptr_t handle, const double * q, const double * v, const double * a, double * out)
{
  Arm & arm = *reinterpret_cast<Arm *>(handle);
  const int n = arm.model.nv;
  const Argument qs = Input(q, n), vs = Input(v, n), as = Input(a, n);
  Output(out, n) = pinocchio::rnea(arm.model, arm.data, qs, vs, as);
}

}  // extern "C"
