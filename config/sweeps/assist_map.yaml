# The paper's central claim as a map (Sec. 6-7.2): where the arm's F_p turns a fall into a hold.  The
# arm-assist scenario (Case 2 nominal with one force ramp after the trajectory) over the wheel torque
# limit and the pressing force, with and without F_p (mpc.use_arm_force).  4 x 4 x 2 = 32 cases of 19 s
# with the planner: about 10 minutes on two cores.
#   piperack sweep config/sweeps/assist_map.yaml --out runs/sweep-assist
description: Wheel torque limit x pressing force, with and without the arm's F_p (base arm_assist.yaml)
base: ../arm_assist.yaml
time_limit_s: 300
axes:
  use_arm_force:                   # one switch: F_p end to end
    key: mpc.use_arm_force
    values: [true, false]
  wheel_limit:                     # eq. (9) [N m]: the MPC's box and the plant's clipping agree
    keys: [plant.wheel_torque_limit, mpc.wheel_torque_limit]
    values: [0.4, 0.55, 0.7, 1.0]
  force_N:                         # the one plateau of the force reference [N]
    key: scenario.force_reference.levels_N
    as_list: true
    values: [3.0, 6.0, 9.0, 12.0]
report:
  x: wheel_limit
  y: force_N
  marks:
    - {label: arm_assist, at: {wheel_limit: 0.55, force_N: 9.0}}
    - {label: Case 2 (9 N), at: {wheel_limit: 1.0, force_N: 9.0}}
