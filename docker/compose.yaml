# piperack across containers: one service per node on the robot network (DDS), the Zenoh router and a
# telemetry client on the monitoring network; only the Zenoh bridge sits on both.
#   docker compose -f docker/compose.yaml up --build
# Every node service runs the same `piperack run SCENARIO --bridge --bag-dir ... --deployment
# docker/deployment.yaml --host SERVICE`: the same effective scenario everywhere (so every launcher knows the
# whole graph), of which each starts only the nodes placed on its host, with that host's DDS settings
# (piperack.deploy). The plant's launcher starts and ends the run and writes summary.json under ./runs
# (docs/DEPLOYMENT.md).
name: piperack

x-node: &node
  image: piperack:latest
  working_dir: /opt/piperack
  volumes:
    - ../runs:/opt/piperack/runs
  restart: "no"
  # Real-time scheduling of a realtime run (docs/SYSTEM.md, "Real-time scheduling"): SCHED_FIFO for the
  # control path and locked memory, as `docker run --cap-add=sys_nice --ulimit rtprio=99 --ulimit memlock=-1`.
  cap_add: [SYS_NICE]
  ulimits:
    rtprio: 99
    memlock: -1

services:
  plant:
    <<: *node
    build: {context: .., dockerfile: docker/Dockerfile}
    command: [piperack, run, config/case2_inspection.yaml, --deployment, docker/deployment.yaml,
              --host, plant, --run-dir, runs/compose-plant, --bridge, --bag-dir, runs/bags,
              --set, "zenoh_bridge_node.bridge.mode=client",
              --set, "zenoh_bridge_node.bridge.connect=['tcp/198.51.100.2:7447']"]
    networks: {robot: {ipv4_address: 192.0.2.10}}
  mpc:
    <<: *node
    command: [piperack, run, config/case2_inspection.yaml, --deployment, docker/deployment.yaml,
              --host, mpc, --run-dir, runs/compose-mpc, --bridge, --bag-dir, runs/bags,
              --set, "zenoh_bridge_node.bridge.mode=client",
              --set, "zenoh_bridge_node.bridge.connect=['tcp/198.51.100.2:7447']"]
    networks: {robot: {ipv4_address: 192.0.2.11}}
    depends_on: [plant]
  arm_controller:
    <<: *node
    command: [piperack, run, config/case2_inspection.yaml, --deployment, docker/deployment.yaml,
              --host, arm_controller, --run-dir, runs/compose-arm, --bridge, --bag-dir, runs/bags,
              --set, "zenoh_bridge_node.bridge.mode=client",
              --set, "zenoh_bridge_node.bridge.connect=['tcp/198.51.100.2:7447']"]
    networks: {robot: {ipv4_address: 192.0.2.12}}
    depends_on: [plant]
  planner:
    <<: *node
    command: [piperack, run, config/case2_inspection.yaml, --deployment, docker/deployment.yaml,
              --host, planner, --run-dir, runs/compose-planner, --bridge, --bag-dir, runs/bags,
              --set, "zenoh_bridge_node.bridge.mode=client",
              --set, "zenoh_bridge_node.bridge.connect=['tcp/198.51.100.2:7447']"]
    networks: {robot: {ipv4_address: 192.0.2.13}}
    depends_on: [plant]
  recorder:
    <<: *node
    command: [piperack, run, config/case2_inspection.yaml, --deployment, docker/deployment.yaml,
              --host, recorder, --run-dir, runs/compose-recorder, --bridge, --bag-dir, runs/bags,
              --set, "zenoh_bridge_node.bridge.mode=client",
              --set, "zenoh_bridge_node.bridge.connect=['tcp/198.51.100.2:7447']"]
    networks: {robot: {ipv4_address: 192.0.2.14}}
    depends_on: [plant]
  zenoh_bridge:
    <<: *node
    command: [piperack, run, config/case2_inspection.yaml, --deployment, docker/deployment.yaml,
              --host, zenoh_bridge, --run-dir, runs/compose-bridge, --bridge, --bag-dir, runs/bags,
              --set, "zenoh_bridge_node.bridge.mode=client",
              --set, "zenoh_bridge_node.bridge.connect=['tcp/198.51.100.2:7447']"]
    networks:
      robot: {ipv4_address: 192.0.2.15}
      monitoring: {ipv4_address: 198.51.100.15}
    depends_on: [zenoh_router]
  zenoh_router:
    <<: *node
    command: [piperack, zenoh-router, --listen, "tcp/198.51.100.2:7447"]
    networks: {monitoring: {ipv4_address: 198.51.100.2}}
    ports: ["127.0.0.1:7447:7447"]
  telemetry:
    <<: *node
    command: [piperack, telemetry, --connect, "tcp/198.51.100.2:7447", --json]
    networks: {monitoring: {ipv4_address: 198.51.100.3}}
    depends_on: [zenoh_router]

networks:
  robot:
    ipam: {config: [{subnet: 192.0.2.0/24}]}
  monitoring:
    ipam: {config: [{subnet: 198.51.100.0/24}]}
