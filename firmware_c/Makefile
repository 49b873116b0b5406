# The gfo core on its own, for firmware users: the host example and the C unit tests.
#
#   make                 build the library object, the host example and the unit tests
#   make test            run the unit tests in several formats (GFO_FRAC_BITS) and the example
#   make sanitize        the same under AddressSanitizer and UndefinedBehaviorSanitizer
#   make CC=clang test   with another compiler; BUILD=dir puts the outputs elsewhere
#   make fuzz            build the libFuzzer harness (fuzz/fuzz_gfo.c, clang, ASan + UBSan) and run
#                        FUZZ_RUNS inputs (default 200000) from a fixed seed
#
# Every build uses the strict flags below; the core itself needs only a C99 compiler with
# <stdint.h> and <stddef.h>.

CC ?= cc
BUILD ?= build
WARNINGS = -std=c99 -Wall -Wextra -Werror -pedantic
OPT ?= -O2
SANITIZE = -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
FORMATS = 8 16 24 28

CORE = src/gfo.c src/gfo_messages.c include/gfo.h
INCLUDES = -Iinclude

FUZZ_CC ?= clang
FUZZ_RUNS ?= 200000
FUZZ_SEED ?= 1
# the harness's model uses __int128 (a GCC/Clang extension): no -pedantic for it
FUZZ_FLAGS = -std=c99 -Wall -Wextra -Werror -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
             -DGFO_MAX_CONTACTS=4 -DGFO_MAX_FACETS=8

.PHONY: all test sanitize fuzz clean

all: $(BUILD)/gfo.o $(BUILD)/host_example $(BUILD)/test_gfo

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/gfo.o: $(CORE) | $(BUILD)
	$(CC) $(WARNINGS) $(OPT) $(INCLUDES) -c src/gfo.c -o $@

$(BUILD)/host_example: examples/host_example.c $(CORE) | $(BUILD)
	$(CC) $(WARNINGS) $(OPT) $(INCLUDES) examples/host_example.c src/gfo.c src/gfo_messages.c -o $@

$(BUILD)/test_gfo: tests/test_gfo.c $(CORE) | $(BUILD)
	$(CC) $(WARNINGS) $(OPT) $(INCLUDES) tests/test_gfo.c -o $@

# one unit-test binary per format, built and run in turn, then the example in the default format
test: | $(BUILD)
	@echo "compiler: $$($(CC) --version | head -n 1)"
	@set -e; for bits in $(FORMATS); do \
	  echo "$(CC) $(WARNINGS) $(OPT) $(EXTRA) -DGFO_FRAC_BITS=$$bits"; \
	  $(CC) $(WARNINGS) $(OPT) $(EXTRA) $(INCLUDES) -DGFO_FRAC_BITS=$$bits tests/test_gfo.c -o $(BUILD)/test_gfo_q$$bits; \
	  $(BUILD)/test_gfo_q$$bits; \
	done
	$(CC) $(WARNINGS) $(OPT) $(EXTRA) $(INCLUDES) examples/host_example.c src/gfo.c src/gfo_messages.c -o $(BUILD)/host_example
	$(BUILD)/host_example

sanitize:
	$(MAKE) test EXTRA="$(SANITIZE)" OPT=-O0

$(BUILD)/fuzz_gfo: fuzz/fuzz_gfo.c $(CORE) | $(BUILD)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(INCLUDES) fuzz/fuzz_gfo.c src/gfo.c src/gfo_messages.c -o $@

fuzz: $(BUILD)/fuzz_gfo
	$(BUILD)/fuzz_gfo -seed=$(FUZZ_SEED) -runs=$(FUZZ_RUNS) -artifact_prefix=$(BUILD)/

clean:
	rm -rf $(BUILD)
