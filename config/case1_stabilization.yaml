# Case 1 of the paper (Sec. 8.1): stabilisation only.  The rover starts with its CoM at
# theta_0 = -0.1745 rad, the arm folded in its rest configuration ("wrapped around the rover") and held
# there; the arm force F_p is off, so the wheels alone bring theta to zero (they saturate at first).
# Run: piperack run config/case1_stabilization.yaml      (docs/SYSTEM.md)
/**:
  ros__parameters:
    run:
      duration: 4.0                      # simulated seconds
      mode: lockstep                     # lockstep | realtime
    scenario:
      name: case1_stabilization
      description_file: robot.yaml
      initial_theta: -0.1745             # theta_0 [rad]; keep equal to plant.initial_theta
      seed: 0
    mpc:                                 # read by mpc_node (and use_arm_force by arm_controller_node)
      horizon: 10
      sample_time: 0.01
      use_arm_force: false               # Case 1: F_p off
      wheel_torque_limit: 1.0            # eq. (9) [N m]; keep equal to plant.wheel_torque_limit
      mass_scale: 1.0                    # exact model

mpc_node:
  ros__parameters:
    use_sim_time: true

arm_controller_node:
  ros__parameters:
    use_sim_time: true
    arm_controller:
      stabilization:
        enabled: false                   # the arm holds its pose

plant_node:
  ros__parameters:
    use_sim_time: true
    plant:
      initial_theta: -0.1745
      initial_theta_dot: 0.0             # [rad/s]: the rover starts at rest
      wheel_torque_limit: 1.0
      noise:
        seed: 0
        theta: 0.0                       # Case 1: exact measurements
