"""The paper's mathematics, one module per section (docs/LAYOUT.md, "Where is equation (N)?").

Pure: numpy, Pinocchio, OSQP; no ROS, no PyBullet, and no I/O beyond reading its inputs.
"""
