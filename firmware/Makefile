# PODA firmware for the ATmega2560 (Arduino Mega 2560) at 16 MHz.
#
#   make                      build/poda.elf at the default 10 Hz tick
#   make TICK_HZ=100          a 100 Hz build
#   make BUILD=/some/dir      put objects and the ELF elsewhere (the Rust
#                             build does this, one directory per variant)
#   make EXTRA_CFLAGS=-D...   extra defines for a variant
#   make INJECT=1             the injection build (a bare Mega driven by host frames)
#
# The harness's build script runs this, so `cargo test` / `cargo run`
# rebuild the ELF whenever a C file changes.

MCU      ?= atmega2560
F_CPU    ?= 16000000UL
TICK_HZ  ?= 10
BAUD     ?= 1000000UL
BUILD    ?= build
# INJECT=1: sensor values come from the host's Inject frames, not the I2C bus
INJECT   ?= 0
CC       := avr-gcc
OBJCOPY  := avr-objcopy
SIZE     := avr-size

CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DTICK_HZ=$(TICK_HZ) -DBAUD=$(BAUD) \
          -std=gnu11 -Os -g -ffp-contract=off -Wall -Wextra -Werror -Wno-unused-parameter \
          -ffunction-sections -fdata-sections \
          -Iinclude -Isrc $(EXTRA_CFLAGS)
ifeq ($(INJECT),1)
CFLAGS += -DPODA_INJECT
endif
LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections -Wl,-Map,$(BUILD)/poda.map

SRCS := $(wildcard src/*.c src/hal/*.c src/drivers/*.c src/estimator/*.c)
OBJS := $(patsubst src/%.c,$(BUILD)/obj/%.o,$(SRCS))
DEPS := $(OBJS:.o=.d)

all: $(BUILD)/poda.elf $(BUILD)/poda.hex

$(BUILD)/obj/%.o: src/%.c Makefile $(BUILD)/cflags
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -MMD -MP -c $< -o $@

# Rebuild everything when the flags change (another TICK_HZ, another variant).
$(BUILD)/cflags: FORCE
	@mkdir -p $(BUILD)
	@echo '$(CFLAGS)' | cmp -s - $@ || echo '$(CFLAGS)' > $@

$(BUILD)/poda.elf: $(OBJS)
	$(CC) $(LDFLAGS) $^ -o $@
	@$(SIZE) $@

$(BUILD)/poda.hex: $(BUILD)/poda.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

clean:
	rm -rf $(BUILD)

.PHONY: all clean FORCE
-include $(DEPS)

# The float conformance program (firmware/conformance/floatconf.c, checked by
# tests/float_conformance/conformance.rs): compiled with the firmware's CFLAGS and
# linked like poda.elf, so it exercises the same float routines.
#   make conformance          $(BUILD)/floatconf.elf
conformance: $(BUILD)/floatconf.elf

$(BUILD)/floatconf.elf: conformance/floatconf.c Makefile $(BUILD)/cflags
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $(BUILD)/floatconf.o
	$(CC) -mmcu=$(MCU) -Wl,--gc-sections -Wl,-Map,$(BUILD)/floatconf.map $(BUILD)/floatconf.o -o $@
	@$(SIZE) $@

.PHONY: conformance
