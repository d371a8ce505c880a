// Pinocchio's forward and inverse dynamics behind a C interface, for the compiled loop.
//
// The compiled closed loop (numba) cannot call Pinocchio's C++ templates, and
// the Python bindings cost more per call than ABA itself on a small arm.
// This file gives the loop plain C functions on a model that Python built:
// the model arrives as Pinocchio's own serialization of it (saveToString), so
// it is the very model the numpy loop uses, and ABA and RNEA are the library's
// own instantiations (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION: the same code
// its Python bindings call), which is why both loops agree bit for bit.
// Built by smc_control/models/pinocchio_bridge.py.

#include <cstdint>
#include <string>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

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

// Return a new arm from Pinocchio's text archive of a model, or 0 if it cannot be read.
std::intptr_t smc_arm_new(const char * archive)
{
  try {
    Arm * arm = new Arm();
    arm->model.loadFromString(std::string(archive));
    arm->data = pinocchio::Data(arm->model);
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
