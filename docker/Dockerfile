# spacebot in a container: the same setup script as the README (scripts/setup.sh), a
# non-root user, and an entrypoint that needs no sourcing. Not built in CI here (no
# Docker engine on the CI machines).
FROM python:3.11-slim-bookworm
RUN apt-get update && apt-get install -y --no-install-recommends \
        build-essential cmake git make && rm -rf /var/lib/apt/lists/*
RUN useradd --create-home --shell /bin/bash spacebot
USER spacebot
WORKDIR /home/spacebot/spacebot
COPY --chown=spacebot:spacebot . .
RUN bash scripts/setup.sh
ENV PATH=/home/spacebot/spacebot/.venv/bin:$PATH \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
ENTRYPOINT ["spacebot"]
CMD ["sim", "--scenario", "config/scenarios/free_floating.yaml", "--quiet", "--metrics", "/tmp/metrics.json"]
