#!/bin/sh
# Build the compiled core with AddressSanitizer and UndefinedBehaviorSanitizer into
# build/asan/ (a copy of the package beside the normal build) and run tests/ccore on it.
# Usage: csrc/sanitize.sh PYTHON [pytest args...]. Exits 0 with a notice where the
# compiler has no sanitizer runtime.
set -eu
PY=${1:?usage: csrc/sanitize.sh PYTHON [pytest args]}
shift
CC=${CC:-gcc}
ASAN=$($CC -print-file-name=libasan.so)
if [ ! -e "$ASAN" ] || [ "$ASAN" = libasan.so ]; then
    echo "test-asan: $CC has no AddressSanitizer runtime; skipped"
    exit 0
fi
rm -rf build/asan build/asan-tmp
mkdir -p build/asan
cp -r src/gimbalkit build/asan/
find build/asan -name '*.so' -delete
find build/asan -name '__pycache__' -prune -exec rm -rf {} +
# -fno-sanitize-recover: an undefined-behaviour report fails the run instead of scrolling by.
CFLAGS="-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g" \
LDFLAGS="-fsanitize=address,undefined" \
    "$PY" setup.py -q build_ext --build-lib build/asan --build-temp build/asan-tmp
# Python itself is not built with ASan: preload the runtime, and leave leak checks off
# (the interpreter keeps its allocations until exit by design).
LD_PRELOAD="$ASAN" ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 \
PYTHONPATH="build/asan:sim" GIMBALKIT_BACKEND=c \
    "$PY" -m pytest tests/ccore -q -p no:cacheprovider "$@"
