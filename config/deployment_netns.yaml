# Deployment used by the multi-host test (tests/system/test_multihost.py): the plant host and the
# controller host form the robot network (DDS); the monitoring host reaches telemetry through Zenoh
# only (the Zenoh router runs on the controller host, on its monitoring-network address).
# Addresses are from the documentation ranges (RFC 5737), used inside the test's network namespaces.
/**:
  ros__parameters:
    deployment:
      domain_id: 91
      hosts:
        plant_host:
          address: 192.0.2.1
          nodes: [plant_node, recorder_node]
        control_host:
          address: 192.0.2.2
          nodes: [mpc_node, arm_controller_node, planner_node, zenoh_bridge_node]
