#!/usr/bin/env bash
# The Dockerfile's steps without a Docker engine: in a Debian bookworm root filesystem
# (the base image's Debian), install the Dockerfile's packages (with Debian's python3,
# where the image has python.org's 3.11), add the non-root user, copy the committed tree
# (git archive HEAD) to its home, run scripts/setup.sh as that user from scratch, then
# the image's default command. Needs root (chroot, bind mounts) and debootstrap:
#   debootstrap --variant=minbase bookworm ROOTFS http://deb.debian.org/debian
#   sudo scripts/docker_steps_chroot.sh ROOTFS
# A host behind a TLS-intercepting proxy: its extra CA certificates
# (/usr/local/share/ca-certificates) and PIP_* settings are passed in.
set -euo pipefail
root=$(cd "${1:?usage: docker_steps_chroot.sh ROOTFS}" && pwd)
repo=$(cd "$(dirname "$0")/.." && pwd)
for d in proc sys dev dev/pts; do mountpoint -q "$root/$d" || mount --bind "/$d" "$root/$d"; done
trap 'for d in dev/pts dev sys proc; do umount "$root/$d" 2>/dev/null || true; done' EXIT
cp /etc/resolv.conf "$root/etc/resolv.conf"
if compgen -G "/usr/local/share/ca-certificates/*.crt" > /dev/null; then
  cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
fi
# the Dockerfile's first RUN (plus python3: the image's base has it, minbase does not)
chroot "$root" bash -c "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
  --no-install-recommends build-essential cmake git make python3 python3-venv python3-dev ca-certificates \
  && update-ca-certificates > /dev/null"
chroot "$root" bash -c "id spacebot > /dev/null 2>&1 || useradd --create-home --shell /bin/bash spacebot"
home="$root/home/spacebot/spacebot"
rm -rf "$home" && mkdir -p "$home"
(cd "$repo" && git archive HEAD) | tar -x -C "$home"
chroot "$root" chown -R spacebot:spacebot /home/spacebot/spacebot
pip_env=$(env | grep -E '^PIP_(CERT|DEFAULT_TIMEOUT|INDEX_URL|EXTRA_INDEX_URL)=' | sed 's/^/export /' | tr '\n' ';' || true)
start=$(date +%s)
chroot "$root" su - spacebot -c "$pip_env cd ~/spacebot && bash scripts/setup.sh"
echo "[docker-steps] setup from scratch: $(( $(date +%s) - start )) s"
# the image's ENV and default CMD
chroot "$root" su - spacebot -c "cd ~/spacebot && export PATH=/home/spacebot/spacebot/.venv/bin:\$PATH \
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST && spacebot sim --scenario config/scenarios/free_floating.yaml \
  --quiet --metrics /tmp/metrics.json"
echo "[docker-steps] the image's default command: exit 0"
