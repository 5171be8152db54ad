#!/usr/bin/env bash
# deploy/rootfs.sh DEST BINARY...: a minimal root filesystem for a container image in DEST:
# the binaries in /usr/local/bin (debug info stripped, symbols kept for backtraces), every
# shared library they load (their `ldd` closure: glibc, libstdc++, libtorch and its CUDA
# libraries for the learner) in /usr/local/lib/gait-rl, the dynamic loader where the binaries'
# PT_INTERP names it, and an empty /tmp. Nothing else: no shell, no package manager. Used by
# build_images.sh here and by the Dockerfiles' build stages, so both make the same images.
set -euo pipefail
if [ "$#" -lt 2 ]; then
  echo "usage: deploy/rootfs.sh DEST BINARY..." >&2
  exit 2
fi
dest="$1"
shift
lib="$dest/usr/local/lib/gait-rl"
mkdir -p "$dest/usr/local/bin" "$lib" "$dest/tmp" "$dest/etc"
chmod 1777 "$dest/tmp"
for binary in "$@"; do
  [ -x "$binary" ] || { echo "rootfs: $binary is not an executable" >&2; exit 1; }
  objcopy --strip-debug "$binary" "$dest/usr/local/bin/$(basename "$binary")"
  # `ldd` lines: "name => /path (addr)", or "/lib64/ld-linux-x86-64.so.2 (addr)" for the loader.
  ldd "$binary" | while read -r first arrow path _; do
    if [ "$arrow" = "=>" ]; then
      [ "$path" = "not" ] && { echo "rootfs: $binary needs $first, which ldd cannot find" >&2; exit 1; }
      [ -e "$lib/$first" ] || cp -L "$path" "$lib/$first"
    elif [ "${first#/}" != "$first" ]; then
      mkdir -p "$dest$(dirname "$first")"
      [ -e "$dest$first" ] || cp -L "$first" "$dest$first"
    fi
  done
done
# Host and user lookups read these; docker and Kubernetes mount /etc/hosts and resolv.conf.
echo "root:x:0:0:root:/:/usr/local/bin/nologin" > "$dest/etc/passwd"
echo "root:x:0:" > "$dest/etc/group"
echo "hosts: files dns" > "$dest/etc/nsswitch.conf"
