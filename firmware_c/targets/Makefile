# Cross builds of the core and of the test firmware.
#
#   make TARGET=m4                  build firmware.elf, bench.elf, probe.elf, gfo.o and gfo_messages.o
#   make TARGET=host                the same firmware for this machine (firmware, probe)
#   make TARGET=m4 BUILD=/tmp/x     build elsewhere (default: build/<target>)
#   make TARGET=m4 BENCH_STEPS=10   steps per gfo_run in bench.elf (default 1000)
#   make TARGET=m4 BUILD=d d/solve_bench.elf   the real-grasp bench (needs d/real_grasps.h: footprint.py)
#
# Targets: host (cc, with UBSan), m0plus (Cortex-M0+, ARMv6-M: runs on QEMU's micro:bit, a
# Cortex-M0), m3 (mps2-an385), m4 (mps2-an386), m7 (mps2-an500), rv32 (rv32imac, QEMU virt).
# Running them under QEMU: fixedpoint/targets.py (python3 targets.py run m4).
#
# The core is built with the same warnings everywhere; OPT sets the optimisation (default -Os,
# the usual choice for microcontroller flash). GFO_MAX_CONTACTS and GFO_MAX_FACETS size the
# solver for the largest built-in test problem (vectors.h checks them).

TARGET ?= host
BUILD ?= build/$(TARGET)
OPT ?= -Os
CORE_LIMITS ?= -DGFO_MAX_CONTACTS=10 -DGFO_MAX_FACETS=8
BENCH_STEPS ?= 1000

CORE := ../src/gfo.c
MESSAGES := ../src/gfo_messages.c
WARNINGS := -std=c99 -pedantic -Wall -Wextra -Werror
CFLAGS = $(WARNINGS) $(OPT) $(ARCH) $(CORE_LIMITS) -I../include -I. -DFW_TARGET='"$(TARGET)"'

ifeq ($(TARGET),host)
CC := cc
ARCH := -fsanitize=undefined -fno-sanitize-recover=undefined
PLATFORM := host
else ifeq ($(TARGET),rv32)
CC := riscv64-unknown-elf-gcc
ARCH := -march=rv32imac -mabi=ilp32 -ffreestanding -ffunction-sections -fdata-sections
PLATFORM := riscv
# the startup code reads and writes CSRs (mtvec, minstret): binutils 2.38+ ask for Zicsr by name
ASM_ARCH := -march=rv32imac_zicsr
# everything lives in RAM on the virt board: a writable, executable segment is intended
LD_ARCH := -Wl,--no-warn-rwx-segments
LDSCRIPT := riscv/virt.ld
else
CC := arm-none-eabi-gcc
PLATFORM := arm
ARCH_COMMON := -mthumb -mfloat-abi=soft -ffreestanding -ffunction-sections -fdata-sections
ifeq ($(TARGET),m0plus)
ARCH := -mcpu=cortex-m0plus $(ARCH_COMMON)
LDSCRIPT := arm/microbit.ld
else ifeq ($(TARGET),m3)
ARCH := -mcpu=cortex-m3 $(ARCH_COMMON)
LDSCRIPT := arm/mps2.ld
else ifeq ($(TARGET),m4)
ARCH := -mcpu=cortex-m4 $(ARCH_COMMON)
LDSCRIPT := arm/mps2.ld
else ifeq ($(TARGET),m7)
ARCH := -mcpu=cortex-m7 $(ARCH_COMMON)
LDSCRIPT := arm/mps2.ld
else
$(error TARGET must be one of host m0plus m3 m4 m7 rv32, not '$(TARGET)')
endif
endif

ifeq ($(TARGET),host)
PROGRAMS := $(BUILD)/firmware $(BUILD)/probe
RUNTIME :=
LDFLAGS := $(ARCH)
else
PROGRAMS := $(BUILD)/firmware.elf $(BUILD)/bench.elf $(BUILD)/probe.elf
RUNTIME := $(BUILD)/start.o $(BUILD)/crt.o
# no C library and no start files: ours; libgcc for the helpers the compiler calls
LDFLAGS = $(ARCH) $(LD_ARCH) -nostdlib -nostartfiles -Wl,--gc-sections -Wl,-Map,$@.map -T$(LDSCRIPT) -Lcommon
LIBS := -lgcc
endif

COMMON_OBJECTS := $(BUILD)/gfo.o $(BUILD)/gfo_messages.o $(BUILD)/fw_text.o $(BUILD)/platform.o $(RUNTIME)

all: $(PROGRAMS) $(BUILD)/gfo.o $(BUILD)/gfo_messages.o

$(BUILD)/gfo.o: $(CORE) ../include/gfo.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/gfo_messages.o: $(MESSAGES) ../include/gfo.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/platform.o: $(PLATFORM)/platform.c fw_platform.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/start.o: $(wildcard $(PLATFORM)/*.S) | $(BUILD)
	$(CC) $(ARCH) $(ASM_ARCH) -c $(wildcard $(PLATFORM)/*.S) -o $@

$(BUILD)/crt.o: common/crt.c fw_platform.h | $(BUILD)
	$(CC) $(CFLAGS) -fno-tree-loop-distribute-patterns -c $< -o $@

$(BUILD)/fw_text.o: fw_text.c fw_text.h fw_platform.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/firmware.o: firmware.c vectors.h fw_case.h fw_platform.h fw_text.h ../include/gfo.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/probe.o: probe.c fw_platform.h | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/bench.o: bench.c vectors.h fw_case.h fw_platform.h fw_text.h ../include/gfo.h | $(BUILD)
	$(CC) $(CFLAGS) -DFW_BENCH_STEPS=$(BENCH_STEPS)u -c $< -o $@

# the real-grasp bench: scripts/footprint.py writes real_grasps.h into $(BUILD) first
$(BUILD)/solve_bench.o: solve_bench.c $(BUILD)/real_grasps.h fw_platform.h fw_text.h ../include/gfo.h | $(BUILD)
	$(CC) $(CFLAGS) -I$(BUILD) -c $< -o $@

$(BUILD)/%.elf: $(BUILD)/%.o $(COMMON_OBJECTS) $(LDSCRIPT) common/sections.ld
	$(CC) $(LDFLAGS) $< $(COMMON_OBJECTS) $(LIBS) -o $@

$(BUILD)/firmware $(BUILD)/probe: $(BUILD)/%: $(BUILD)/%.o $(COMMON_OBJECTS)
	$(CC) $(LDFLAGS) $< $(COMMON_OBJECTS) -o $@

$(BUILD):
	mkdir -p $@

.PHONY: all
