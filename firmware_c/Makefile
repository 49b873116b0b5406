# The gfo core on its own, for firmware users: the host example and the C unit tests.
#
#   make                 build the library object, the host example and the unit tests
#   make test            run the unit tests in several formats (GFO_FRAC_BITS) and the example
#   make sanitize        the same under AddressSanitizer and UndefinedBehaviorSanitizer
#   make CC=clang test   with another compiler; BUILD=dir puts the outputs elsewhere
#
# Every build uses the strict flags below; the core itself needs only a C99 compiler with
# <stdint.h> and <stddef.h>.

CC ?= cc
BUILD ?= build
WARNINGS = -std=c99 -Wall -Wextra -Werror -pedantic
OPT ?= -O2
SANITIZE = -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
FORMATS = 8 16 24 28

CORE = src/gfo.c include/gfo.h
INCLUDES = -Iinclude

.PHONY: all test sanitize clean

all: $(BUILD)/gfo.o $(BUILD)/host_example $(BUILD)/test_gfo

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/gfo.o: $(CORE) | $(BUILD)
	$(CC) $(WARNINGS) $(OPT) $(INCLUDES) -c src/gfo.c -o $@

$(BUILD)/host_example: examples/host_example.c $(CORE) | $(BUILD)
	$(CC) $(WARNINGS) $(OPT) $(INCLUDES) examples/host_example.c src/gfo.c -o $@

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
	$(CC) $(WARNINGS) $(OPT) $(EXTRA) $(INCLUDES) examples/host_example.c src/gfo.c -o $(BUILD)/host_example
	$(BUILD)/host_example

sanitize:
	$(MAKE) test EXTRA="$(SANITIZE)" OPT=-O0

clean:
	rm -rf $(BUILD)
