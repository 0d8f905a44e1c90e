#!/bin/sh
# Installs the AVR toolchain and simavr (firmware tests), and the aarch64 cross compiler
# and qemu-user (`make test-aarch64`), from the system's packages when any is missing.
# Needs root (or sudo); prints what it would do otherwise.
set -e
need=""
command -v avr-gcc >/dev/null 2>&1 || need="$need gcc-avr"
[ -f /usr/lib/avr/include/avr/io.h ] || need="$need avr-libc"
command -v simavr >/dev/null 2>&1 || need="$need simavr"
[ -f /usr/include/simavr/sim_avr.h ] || need="$need libsimavr-dev"
command -v aarch64-linux-gnu-gcc >/dev/null 2>&1 || need="$need gcc-aarch64-linux-gnu"
[ -f /usr/aarch64-linux-gnu/include/stdio.h ] || need="$need libc6-dev-arm64-cross"
command -v qemu-aarch64 >/dev/null 2>&1 || need="$need qemu-user"
[ -z "$need" ] && exit 0
if [ "$(id -u)" = 0 ]; then SUDO=""; elif command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
  echo "firmware toolchain missing ($need); install as root: apt-get install$need" >&2; exit 1; fi
echo "installing firmware toolchain:$need"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $need >/dev/null
