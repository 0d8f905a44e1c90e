#!/bin/sh
# Cross-builds the C core (csrc/) and the firmware's portable core (firmware_bridge/core)
# for aarch64 (the Raspberry Pi's 64-bit CPU) and runs their C-level tests under qemu-user:
#   * csrc/tests/bits.c, built for the host and for aarch64 with setup.py's flags, must print
#     the same bits (every output quaternion of the classic filters, as IEEE-754 hex);
#   * firmware_bridge/tests/test_core.c runs the shared vector file (PROTOCOL.md) on aarch64.
# Skipped, with the reason, where gcc-aarch64-linux-gnu, libc6-dev-arm64-cross or qemu-user
# is missing (`make toolchain` installs them). This checks instructions and results, not
# the timing of a Pi.
set -e
cd "$(dirname "$0")/.."
CROSS=aarch64-linux-gnu-gcc
QEMU=qemu-aarch64
SYSROOT=/usr/aarch64-linux-gnu
missing=""
command -v $CROSS >/dev/null 2>&1 || missing="$missing gcc-aarch64-linux-gnu"
[ -f $SYSROOT/include/stdio.h ] || missing="$missing libc6-dev-arm64-cross"
command -v $QEMU >/dev/null 2>&1 || missing="$missing qemu-user"
if [ -n "$missing" ]; then
  echo "test-aarch64: SKIPPED (missing:$missing; install with 'make toolchain')"
  exit 0
fi
OUT=build/aarch64
mkdir -p $OUT
# The flags of setup.py's extension build: no FMA contraction, no fast math (aarch64 gcc
# contracts a*b+c into one fused instruction by default, which changes the last bits).
CFLAGS="-std=c99 -O3 -ffp-contract=off -fno-fast-math -fno-math-errno -fno-trapping-math -Wall -Wextra -Werror -Icsrc"
BITS_SRC="csrc/tests/bits.c csrc/gk_madgwick.c csrc/gk_mahony.c csrc/gk_complementary.c csrc/gk_classic.c"
${CC:-cc} $CFLAGS -o $OUT/bits-host $BITS_SRC -lm
$CROSS $CFLAGS -o $OUT/bits-aarch64 $BITS_SRC -lm
$OUT/bits-host > $OUT/bits-host.txt
$QEMU -L $SYSROOT $OUT/bits-aarch64 > $OUT/bits-aarch64.txt
if ! cmp -s $OUT/bits-host.txt $OUT/bits-aarch64.txt; then
  echo "test-aarch64: FAIL: the C core's bits differ between $(uname -m) and aarch64" >&2
  diff $OUT/bits-host.txt $OUT/bits-aarch64.txt | head -5 >&2
  exit 1
fi
echo "test-aarch64: C core: $(wc -l < $OUT/bits-host.txt) quaternions bit-identical on $(uname -m) and aarch64"
CORE="firmware_bridge/core/cobs.c firmware_bridge/core/crc16.c firmware_bridge/core/frame.c firmware_bridge/core/command.c firmware_bridge/core/mpu6050.c firmware_bridge/core/report.c"
$CROSS -std=c99 -O1 -Wall -Wextra -Werror -Ifirmware_bridge/core -o $OUT/test_core firmware_bridge/tests/test_core.c $CORE
$QEMU -L $SYSROOT $OUT/test_core firmware_bridge/vectors/frames.txt
echo "test-aarch64: firmware core and shared vectors pass on aarch64"
