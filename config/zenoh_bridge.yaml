# zenoh_bridge_node: ROS 2 -> Zenoh for remote monitoring (docs/ZENOH.md). Defaults shown.
zenoh_bridge_node:
  ros__parameters:
    bridge:
      mode: peer                          # peer | client (a client needs `connect`)
      listen: ['tcp/127.0.0.1:7447']      # loopback only; peer mode only
      connect: []                         # routers/peers to join (tcp/HOST:PORT), retried for ever
      namespace: /                        # Zenoh key = <namespace>/<topic without leading />
      allow: ['.*']                       # regexes, full-name match; forwarded if allowed and not denied
      deny: ['/parameter_events', '/rosout']
      max_frequencies: []                 # '<regex>=<Hz>' downsampling, first match (regex searched)
      priorities: ['/diagnostics=interactive_high']  # '<regex>=<zenoh priority>', first match (regex
                                          # searched); unmatched topics: data. One lane (queue + thread)
                                          # per priority: alarms never wait behind data on a slow link
      drop_policy: oldest                 # lane queue full: drop its oldest sample | the newest one
      zenoh_to_ros: []                    # '/topic=pkg/msg/Type': the only topics written into ROS
      subscription_depth: 100             # KEEP_LAST depth of the bridge's readers [samples]
      queue_size: 1000                    # ROS -> Zenoh queue of each lane; full = drop by drop_policy and count [samples]
      discovery_period: 0.5               # ROS graph scan period [s]
      diagnostics_period: 1.0             # /diagnostics period [s]
      reconnect_period: 0.25              # first Zenoh reconnection period [s] (backs off to 4x)
      connect_timeout: 5.0                # client mode: how long start-up waits for a router [s]
      zenoh_config: ''                    # zenoh's own JSON5 (users/passwords, TLS); '' = none
