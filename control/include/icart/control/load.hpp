#pragma once
/// @file Gains that follow the carried load (docs/control.md, "Gains from
/// the car's mass").
#include "icart/control/controllers.hpp"

namespace icart::control {

/// What a pair carries: the assembly's mass (car and both lifters) and its
/// yaw inertia about the car centre.
struct Load {
  double mass = 146.0;    ///< [kg]
  double inertia = 50.0;  ///< [kg m^2]
};

/// The controller's gains for `load`, from gains tuned for `tuned_for`:
/// the impedance's M, D and K are scaled by s^(1/2) X s^(1/2), with
/// s = diag(m, m, I) / diag(m0, m0, I0). Each axis then keeps the natural
/// frequency and damping ratio it was tuned with, and the model's
/// displacement under the forces that grow with the load (rolling friction
/// and the inertial force, both proportional to the mass) stays what it
/// was for the tuned load. The estimator's gains, the deadband and the
/// timing are left as tuned. Throws std::invalid_argument for a load that
/// is not positive.
ControllerParams scale_for_load(const ControllerParams& tuned, const Load& tuned_for, const Load& load);

}  // namespace icart::control
