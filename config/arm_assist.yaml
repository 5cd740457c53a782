# Arm assist, the paper's central claim (Sec. 6-7.2): "when the wheel torques saturate, the stabilization
# task leverages the ... arm" so that the rover is held where the wheels alone cannot hold it.
# Case 2 nominal (config/case2_nominal.yaml verbatim but for the values marked ARM ASSIST; a test checks)
# with the wheels limited to 0.55 N m per side and the probe's force ramped straight to 9 N: pressing on
# pipe 2 from below turns the rover about the support pipe with 0.48 m x 9 N = 4.3 N m, more than
# 2 (R_p / R_w) 0.55 = 4.3 N m the wheels can give with anything left for control.  With F_p the MPC
# makes up the rest through the arm: in contact the pipe pushes back on the probe, so the arm realises the
# MPC's moment as a change of the pressing force (docs/STABILIZATION.md, "Contact assist").  The arm's
# own motion cannot do it: `piperack assist config/case1_stabilization.yaml` measures that bound.
#   piperack run config/arm_assist.yaml                               -> held, the force yields
#   piperack run config/arm_assist.yaml --set mpc.use_arm_force=false -> falls when the force nears 9 N
/**:
  ros__parameters:
    scenario:
      name: arm_assist                   # ARM ASSIST
      description_file: robot.yaml       # robot and pipe rack, relative to this file
      initial_theta: -0.1745             # theta_0, whole-robot CoM angle about the support pipe [rad]
      seed: 7                            # every random draw of a run (measurement noise)
      force_reference:                   # f_des(t) along the probe z axis (Fig. 9): quintic ramps
        levels_N: [9.0]                  # ARM ASSIST: one ramp to 9 N
        ramp_start_s: [13.0]             # ARM ASSIST: after the 12.752 s trajectory
        ramp_duration_s: 2.0
    run:                                 # piperack.launch.scenario.RunParams (docs/SYSTEM.md)
      duration: 19.0                     # ARM ASSIST: the ramp and 4 s at 9 N
      mode: lockstep                     # lockstep | realtime
    mpc:                                 # read by mpc_node (and use_arm_force by arm_controller_node)
      horizon: 10
      sample_time: 0.01
      use_arm_force: true
      wheel_torque_limit: 0.55           # ARM ASSIST: eq. (9) [N m]; = plant.wheel_torque_limit
      mass_scale: 1.0                    # exact model
      disturbance_filter: 0.2            # offset-free MPC: observer gain of the contact's moment (docs/MPC.md)
      theta_filter: 0.02                 # complementary theta filter: theta noise x0.1 (docs/MPC.md)

planner_node:
  ros__parameters:
    use_sim_time: true
    publish_rate_hz: 100.0               # /planner/ee_trajectory samples per second (control rate)
    planner:                             # Algorithm 1 in the sagittal plane (docs/PLANNER.md)
      grid:
        origin: [-2.2, 1.3]              # (y, z) of the grid's lower corner: a 2 m box around S
        size: [2.0, 2.0]
        resolution: 0.05
        connectivity: 4                  # 4 or 8
      robot_radius: 0.0275               # half-width of an arm module
      safety_margin: 0.01                # obstacles are inflated by robot_radius + safety_margin
      # extra_obstacles:                 # further rack parts, true shapes, named sub-maps:
      #   beam:      {shape: rectangle, lower: [-2.0, 1.4], upper: [-0.4, 1.45]}
      #   cable_run: {shape: circle, center: [-1.9, 2.6], radius: 0.05}
    timing:
      mode: limits                       # limits (from `limits`; the paper's `given` 1 s + 1 s through
                                         # the gap needs 16 rad/s joint speeds: docs/ARM_REFERENCE.md)
      unfold_s: 6.0                      # rest -> first inspection configuration
      path_s: 2.0                        # through the planned waypoints (1 s + 1 s in the paper)
      path_split: equal                  # equal or length (shares of path_s per planned segment)
      approach_s: 1.5                    # up to the inspection pose
      hold_s: 1.5
      limits:
        max_speed: 0.2
        max_acceleration: 0.5
        max_angular_speed: 1.0
        max_angular_acceleration: 2.0
    final_pose:
      standoff: 0.01                     # probe tip below the inspected pipe's surface
      approach_length: 0.10              # vertical last segment, from below
      probe_roll: -0.6                   # probe turned about its axis on the approach: the wrist clears pipe 2 in contact

mpc_node:
  ros__parameters:
    use_sim_time: true

arm_controller_node:
  ros__parameters:
    use_sim_time: true
    arm_controller:                      # piperack.core.hybrid_control.HybridParams (docs/HYBRID_CONTROL.md)
      k_p: 270.0
      k_d: 35.0
      k_pf: 1.0
      k_if: 3.0
      friction_compensation: 0.05        # = plant.joint_friction: fed forward along the arm reference's motion
      roll_filter: 0.02                  # complementary roll filter: pipe 2 placed without the roll noise
      contact_force_on: 0.5              # contact latch on the measured probe force [N] (docs/HYBRID_CONTROL.md)
      contact_force_off: 0.1
      stabilization:                     # ARM ASSIST: F_p through the pressing force in contact
        contact_assist: true
    arm_reference:                       # piperack.core.arm_reference.ArmReferenceParams (docs/ARM_REFERENCE.md)
      contact_s: 1.0                     # the posture follows the probe onto pipe 2 after the plan

plant_node:
  ros__parameters:
    use_sim_time: true
    plant:                               # piperack.sim.params.PlantParams (docs/PLANT.md)
      initial_theta: -0.1745             # = scenario.initial_theta
      wheel_torque_limit: 0.55           # ARM ASSIST
      noise:
        seed: 7                          # = scenario.seed
        theta: 0.0                       # exact measurements
