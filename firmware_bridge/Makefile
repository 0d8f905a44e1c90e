# gimbalkit bridge firmware (ATmega328P @ 16 MHz, bare metal on avr-libc).
#   make            build/firmware_bridge.elf and .hex, checked against the budgets
#   make test       host unit tests of the portable core (sanitizers), the simavr
#                   harness, and the end-to-end simavr tests (pytest tests/firmware)
#   make flash PORT=/dev/ttyUSB0   flash an Uno/Nano with avrdude (Optiboot, 115200)

MCU      ?= atmega328p
F_CPU    ?= 16000000UL
BAUD     ?= 1000000
BUILD    ?= build
FLASH_BUDGET ?= 16384
RAM_BUDGET   ?= 1024

CORE_SRC := core/cobs.c core/crc16.c core/frame.c core/command.c core/mpu6050.c core/report.c
AVR_SRC  := avr/main.c avr/uart.c avr/twi.c avr/clock_pwm.c avr/sensor.c
HDRS     := $(wildcard core/*.h avr/*.h)

AVR_CC   := avr-gcc
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DBRIDGE_BAUD=$(BAUD)UL -Os -std=c99 \
	-Wall -Wextra -Werror -ffunction-sections -fdata-sections -Icore -Iavr
AVR_LDFLAGS := -Wl,--gc-sections

HOST_CC  ?= gcc
HOST_CFLAGS := -std=c99 -O1 -g -Wall -Wextra -Werror -fsanitize=address,undefined \
	-fno-sanitize-recover=all -Icore
SIM_CFLAGS := -std=gnu99 -O2 -g -Wall -Wextra -Werror -I/usr/include/simavr
SIM_LIBS := -lsimavr -lutil -lm

PYTHON ?= $(firstword $(abspath $(wildcard ../.venv/bin/python)) python3)

.PHONY: all test unit sim-tests size toolchain flash clean

all: $(BUILD)/firmware_bridge.hex size

toolchain:
	@sh tools/install-toolchain.sh

$(BUILD):
	mkdir -p $@

$(BUILD)/firmware_bridge.elf: $(CORE_SRC) $(AVR_SRC) $(HDRS) | $(BUILD)
	@command -v $(AVR_CC) >/dev/null || { echo "avr-gcc missing: run 'make -C firmware_bridge toolchain'" >&2; exit 1; }
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ $(CORE_SRC) $(AVR_SRC)
	avr-objdump -d -S $@ > $(BUILD)/firmware_bridge.lst

# Test build: the same firmware plus a host command that hangs the main loop, for the
# watchdog test in simavr. Never flash it.
$(BUILD)/firmware_bridge_hooks.elf: $(CORE_SRC) $(AVR_SRC) $(HDRS) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) -DBRIDGE_TEST_HOOKS $(AVR_LDFLAGS) -o $@ $(CORE_SRC) $(AVR_SRC)

$(BUILD)/firmware_bridge.hex: $(BUILD)/firmware_bridge.elf
	avr-objcopy -O ihex -R .eeprom $< $@

# Flash = .text + .data (initialisers live in flash), RAM = .data + .bss;
# the build fails when either exceeds its budget.
size: $(BUILD)/firmware_bridge.elf
	@sh tools/check-budget.sh $< $(FLASH_BUDGET) $(RAM_BUDGET)

$(BUILD)/test_core: tests/test_core.c $(CORE_SRC) $(HDRS) | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) -o $@ tests/test_core.c $(CORE_SRC)

$(BUILD)/frame_tool: tests/frame_tool.c $(CORE_SRC) $(HDRS) | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) -o $@ tests/frame_tool.c $(CORE_SRC)

$(BUILD)/bridge_sim: sim/bridge_sim.c sim/mpu6050_sim.c sim/mpu6050_sim.h sim/motion.c sim/motion.h | $(BUILD)
	$(HOST_CC) $(SIM_CFLAGS) -o $@ sim/bridge_sim.c sim/mpu6050_sim.c sim/motion.c $(SIM_LIBS)

unit: $(BUILD)/test_core
	$(BUILD)/test_core vectors/frames.txt

sim-tests: all $(BUILD)/bridge_sim
	cd .. && $(PYTHON) -m pytest tests/firmware -q -m 'not hardware'

test: unit sim-tests

flash: $(BUILD)/firmware_bridge.hex
	avrdude -p m328p -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
