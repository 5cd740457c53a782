# Which pipe racks and starts the robot can inspect (docs/RACKS.md): Case 2 (the paper's inspection,
# base case2_inspection.yaml) over the rack's geometry and the start tilt, each case its own world
# (RUN_DIR/world from robot.yaml with the case's --set description.* overrides).  The support pipe
# stays where robot.yaml puts it; the inspected pipe is placed relative to it.  The ranges span what
# the arm reaches: 18 modules of 0.0525 m (0.95 m of arm) at +-1.05 rad, the tilt joint at +-pi/2;
# nearer than about 0.45 m the tilt joint binds, beyond 0.60-0.66 m the modules cannot bend the arm under
# the pipe in the approach's time (docs/RACKS.md).
# A case is held (ran to the end: no fall, within report.bounds), refused before the start (the plan or
# the whole-arm reference is infeasible: the row names what binds) or failed (started, then fell or broke
# a bound).  4 x 3 x 2 x 2 x 2 = 96 cases; a refused case costs a few seconds, a run 40-90 s of CPU.
#   piperack sweep config/sweeps/geometry_atlas.yaml --out runs/geometry-atlas
description: Geometry atlas - Case 2 over the pipe spacing, the height offset, both radii and the start tilt
base: ../case2_inspection.yaml
time_limit_s: 900
axes:
  spacing:                         # support pipe's centre y - inspected pipe's [m] (the paper's: 0.48)
    key: description.rack.inspected.spacing
    values: [0.44, 0.48, 0.56, 0.64]
  height_offset:                   # inspected pipe's centre z - support pipe's [m] (the paper's: 0)
    key: description.rack.inspected.height_offset
    values: [-0.05, 0.0, 0.05]
  inspected_radius:                # [m] (the paper's: 0.1368, a 10.8" pipe)
    key: description.rack.inspected.radius
    values: [0.1368, 0.165]
  support_radius:                  # [m] (the paper's: 0.1368)
    key: description.rack.support.radius
    values: [0.1368, 0.165]
  theta_0:                         # start tilt: the whole robot's CoM angle about the support pipe [rad]
    keys: [plant.initial_theta, scenario.initial_theta]
    values: [-0.25, -0.1745]
report:
  x: spacing
  y: height_offset
  worst: 5
  bounds:                          # a case that started must keep these to hold (else it failed)
    constraint_violations: {max: 0}
    min_obstacle_distance_m: {min: 0.03}   # the arm-pipe clearance d0 [m]
    force_rmse_N_*: {below: 0.3}           # every force plateau [N]
  marks:
    - {label: paper, at: {spacing: 0.48, height_offset: 0.0, inspected_radius: 0.1368, support_radius: 0.1368,
                          theta_0: -0.1745}}
