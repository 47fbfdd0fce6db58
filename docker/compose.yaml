services:
  spacebot:
    build: { context: .., dockerfile: docker/Dockerfile }
    environment:
      ROS_DOMAIN_ID: "42"
    command: ["sim", "--scenario", "config/scenarios/free_floating.yaml"]
