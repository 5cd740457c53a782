# Deployment of docker/compose.yaml: every node in its own container ("host") on the robot network.
# Replace the addresses by your robot network's when the containers run on different computers
# (docs/DEPLOYMENT.md); the documentation range 192.0.2.0/24 (RFC 5737) stands in for it here.
/**:
  ros__parameters:
    deployment:
      domain_id: 42
      hosts:
        plant:          {address: 192.0.2.10, nodes: [plant_node]}
        mpc:            {address: 192.0.2.11, nodes: [mpc_node]}
        arm_controller: {address: 192.0.2.12, nodes: [arm_controller_node]}
        planner:        {address: 192.0.2.13, nodes: [planner_node]}
        recorder:       {address: 192.0.2.14, nodes: [recorder_node]}
        zenoh_bridge:   {address: 192.0.2.15, nodes: [zenoh_bridge_node]}
