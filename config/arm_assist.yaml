# Arm assist, the paper's central claim (Sec. 6-7): the wheels alone cannot hold the rover, the arm's
# help (F_p, priority 2 of eq. 17) can.  The wheel torque limit is lowered to 0.3 N m per equivalent
# wheel: statically that holds |theta| <= 6.0 deg (REFERENCE.md), and the rover starts at
# theta_0 = -0.1745 rad (10 deg), which needs 0.50 N m per side.  The arm holds its probe pose (no
# planner) and may move its mass in the null space of that task.
#   piperack run config/arm_assist.yaml                               -> held
#   piperack run config/arm_assist.yaml --set mpc.use_arm_force=false -> falls
/**:
  ros__parameters:
    run:
      duration: 4.0
      mode: lockstep
    scenario:
      name: arm_assist
      description_file: robot.yaml
      initial_theta: -0.1745             # = plant.initial_theta
      seed: 0
    mpc:                                 # read by mpc_node (and use_arm_force by arm_controller_node)
      horizon: 10
      sample_time: 0.01
      use_arm_force: true                # false: F_p off end to end (MPC and the arm's priority 2)
      wheel_torque_limit: 0.3            # = plant.wheel_torque_limit
      mass_scale: 1.0

mpc_node:
  ros__parameters:
    use_sim_time: true

arm_controller_node:
  ros__parameters:
    use_sim_time: true
    arm_controller:
      stabilization:
        enabled: true

plant_node:
  ros__parameters:
    use_sim_time: true
    plant:
      initial_theta: -0.1745
      wheel_torque_limit: 0.3
      noise:
        seed: 0
        theta: 0.0
