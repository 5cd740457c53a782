# zenoh_bridge_node of one robot of a fleet watched over a thin link (docs/ZENOH.md, "Thin links").
# Each robot runs it with its own `namespace` (/rover1, /rover2, ...) and the robot side's router in
# `connect`, e.g. a second params file: `bridge: {namespace: /rover2, connect: ['tcp/127.0.0.1:7447']}`.
# Budget: the 100 Hz series at 10 Hz and the 10 Hz ones as they are take about 0.3 Mbit/s per robot
# (CDR plus zenoh framing), so three robots fit a 2 Mbit/s link with room for bursts.
zenoh_bridge_node:
  ros__parameters:
    bridge:
      mode: client
      listen: []
      connect: ['tcp/127.0.0.1:7447']    # the robot side's router, which joins the thin link
      namespace: /rover1
      deny: ['/parameter_events', '/rosout']
      max_frequencies: ['^/(plant/truth|mpc/status|arm/status|clock)$=10']
      priorities: ['/diagnostics=interactive_high']   # alarms and the bridge's counters ahead of data
      drop_policy: oldest                 # a monitor wants the freshest samples when the link falls behind
      queue_size: 1000
      diagnostics_period: 1.0
