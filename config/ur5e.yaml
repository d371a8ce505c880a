# The UR5e (smc_control/descriptions/ur5e.urdf) with a 20 % heavier true plant than the
# controllers' model and Coulomb friction, tracking 0.5 sin(pi t) / 0.5 cos(pi t) per joint.
# Gains for this arm: the thesis arm's defaults are too soft for its light wrist (wrist 3
# moves about 2.6e-4 kg m^2, so 0.02 N m of friction is 77 rad/s^2 there) and rbf_smc's
# Kv, a torque per unit of s, must stay below about M_ii / dt on each joint. SMC switches
# implicitly (issue 26): with sign switching its chattering (RMS 122 N m at the shoulder)
# held the shoulder at its 150 N m rating for 1.3 s of 10; implicit switching, with the
# same gains, stays below 97 N m there once the start (17 ms at the base's rating) is over.
# Load with: ros2 run smc_control robot_sim --ros-args --params-file config/ur5e.yaml,
# or smc_control simulate --system urdf --params config/ur5e.yaml.
/**:
  ros__parameters:
    plant: {urdf: ur5e, mass_scale: 1.2, friction: true}
    reference: {amplitude: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]}
robot_sim:
  ros__parameters:
    initial_state: [0.0, 0.5, 0.0, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
smc:
  ros__parameters:
    switching: implicit
    lambda: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    k: [30.0, 30.0, 30.0, 30.0, 30.0, 150.0]
rbf_smc:
  ros__parameters:
    switching: implicit
    lambda: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
    kv: [150.0, 150.0, 30.0, 1.0, 0.3, 0.03]
    gamma: 300.0
