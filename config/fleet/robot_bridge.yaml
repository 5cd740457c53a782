# The Zenoh bridge of one robot of a fleet (docs/ZENOH.md, "Fleet monitoring"): a client of the robots'
# router, its keys under the robot's name.  With `piperack run --namespace rover1 --bridge this-file`
# the topics are already /rover1/...: keep `namespace: /`.  A robot whose nodes run without a ROS
# namespace (its own ROS domain, e.g. a replay) sets `namespace: /rover2` here instead.
zenoh_bridge_node:
  ros__parameters:
    bridge:
      mode: client
      connect: ['tcp/127.0.0.1:7447']     # the robots' router (`piperack zenoh-router`)
      listen: []
      namespace: /
