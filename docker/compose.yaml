services:
  spacebot:
    build: { context: .., dockerfile: docker/Dockerfile }
    environment:
      ROS_DOMAIN_ID: "42"
    # `spacebot launch --realtime` puts its nodes under SCHED_FIFO (--sched fifo); the
    # container's non-root user may do so only up to its rtprio limit (the launch falls
    # back to --sched nice, with a warning, otherwise)
    cap_add: [SYS_NICE]
    ulimits:
      rtprio: 99
    command: ["sim", "--scenario", "config/scenarios/free_floating.yaml"]
