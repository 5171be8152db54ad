#!/usr/bin/env bash
# deploy/build_images.sh: builds the learner and actor images here, without pulling anything
# (no registry is needed): release binaries, their shared libraries (deploy/rootfs.sh) and the
# configs, imported with `docker import`. The result matches what the Dockerfiles build where a
# registry is reachable. An image whose content has not changed is not imported again.
# Prints each image's size. Tags: deploy/images.env.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/env.sh
scripts/setup.sh >/dev/null
source scripts/env.sh
source deploy/images.env
command -v docker >/dev/null || { echo "build_images: docker not found" >&2; exit 1; }

cargo build --release --quiet -p gait-learner -p gait-actor -p gait-cli
bin="$CARGO_TARGET_DIR/release"
work="$GAIT_CACHE_DIR/images"
mkdir -p "$work"

# The fingerprint of an image's content: its binaries' bytes, the shared libraries they load
# (path, size, time), the configs, the image settings and these scripts. Computed before
# anything is copied, so an unchanged image costs a second.
fingerprint() {
  local name="$1"
  shift
  {
    sha256sum "$@" deploy/rootfs.sh deploy/build_images.sh
    for binary in "$@"; do
      ldd "$binary" | awk '$2 == "=>" { print $3 }' | xargs -r stat -L -c '%n %s %Y'
    done
    [ "$name" = learner ] && sha256sum configs/*.toml
    printf '%s\n' "${changes[@]}"
  } | sha256sum | cut -c1-16
}

# build IMAGE NAME CHANGES... -- BINARIES...
build() {
  local image="$1" name="$2"
  shift 2
  changes=()
  while [ "$1" != "--" ]; do changes+=(--change "$1"); shift; done
  shift
  local content
  content="$(fingerprint "$name" "$@")"
  if [ "$(docker image inspect -f '{{index .Config.Labels "org.gait-rl.content"}}' "$image" 2>/dev/null || true)" = "$content" ]; then
    echo "build_images: $image is up to date"
  else
    local previous root="$work/$name"
    previous="$(docker image inspect -f '{{.Id}}' "$image" 2>/dev/null || true)"
    rm -rf "$root"
    deploy/rootfs.sh "$root" "$@"
    if [ "$name" = learner ]; then
      mkdir -p "$root/etc/gait-rl/configs" "$root/runs"
      cp configs/*.toml "$root/etc/gait-rl/configs/"
    fi
    tar --sort=name --mtime=@0 --owner=0 --group=0 --numeric-owner -C "$root" -c . |
      docker import "${changes[@]}" \
        --change "LABEL org.gait-rl.content=$content" \
        --change "LABEL org.opencontainers.image.source=https://github.com/gait-rl/gait-rl" \
        - "$image" >/dev/null
    rm -rf "$root"
    # The image this one replaces would stay behind untagged (gigabytes for the learner).
    if [ -n "$previous" ]; then docker image rm "$previous" >/dev/null 2>&1 || true; fi
    echo "build_images: imported $image"
  fi
  local bytes
  bytes="$(docker image inspect -f '{{.Size}}' "$image")"
  awk -v image="$image" -v bytes="$bytes" 'BEGIN { printf "build_images: %-28s %8.1f MB\n", image, bytes / 1e6 }'
}

common=('ENV PATH=/usr/local/bin' 'ENV LD_LIBRARY_PATH=/usr/local/lib/gait-rl')
build "$GAIT_ACTOR_IMAGE" actor "${common[@]}" \
  'ENTRYPOINT ["/usr/local/bin/gait-actor"]' \
  -- "$bin/gait-actor"
build "$GAIT_LEARNER_IMAGE" learner "${common[@]}" \
  'WORKDIR /runs' 'VOLUME /runs' 'EXPOSE 50051 9090' \
  'ENTRYPOINT ["/usr/local/bin/gait-learner"]' \
  'CMD ["/etc/gait-rl/configs/walk_torque_ppo.toml", "--run-dir", "/runs/walk_torque_ppo", "--listen", "0.0.0.0:50051", "--metrics-listen", "0.0.0.0:9090"]' \
  -- "$bin/gait-learner" "$bin/gait"
