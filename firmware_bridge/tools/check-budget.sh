#!/bin/sh
# Print the size report of an AVR ELF and fail when flash or static RAM is over budget.
# usage: check-budget.sh ELF FLASH_BYTES RAM_BYTES
set -e
elf=$1; flash_max=$2; ram_max=$3
avr-size --format=avr --mcu=atmega328p "$elf" 2>/dev/null || avr-size -A "$elf"
sizes=$(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} $1==".bss"{b=$2} $1==".noinit"{n=$2}
  END{printf "%d %d %d %d", t, d, b, n}')
set -- $sizes
text=$1; data=$2; bss=$3; noinit=$4
flash=$((text + data)); ram=$((data + bss + noinit))
echo "budget: flash $flash / $flash_max bytes (.text $text + .data $data), static RAM $ram / $ram_max bytes (.data $data + .bss $bss + .noinit $noinit)"
fail=0
[ "$flash" -le "$flash_max" ] || { echo "FLASH BUDGET EXCEEDED: $flash > $flash_max" >&2; fail=1; }
[ "$ram" -le "$ram_max" ] || { echo "RAM BUDGET EXCEEDED: $ram > $ram_max" >&2; fail=1; }
exit $fail
