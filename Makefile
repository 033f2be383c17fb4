# armpose: one entry point for building, testing, benchmarking and the demo.
# Everything is built out of tree under build/.

BUILD      ?= build
HOST       := $(BUILD)/host
SAN        := $(BUILD)/host-san
PYTHON     := .venv/bin/python
PYENV      := PYTHONPATH=scripts

CC         ?= cc
WARNINGS   := -Wall -Wextra -Wpedantic -Wshadow -Wdouble-promotion -Wconversion \
              -Wstrict-prototypes -Wmissing-prototypes -Werror
CPPFLAGS   := -Ifirmware -Ifirmware/fixed -Ifirmware/app -Ifirmware/can -Ihal -Ihal/replay -Ihost_sim -MMD -MP
TEST_DEFS  := -DTEST_SOURCE_DIR=\"$(CURDIR)/tests\"
CFLAGS     := -std=c99 -O3 -fno-math-errno -g $(WARNINGS)
SANITIZE   := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
LDLIBS     := -lm

# The estimator core, the board application (without the board's main) and the CAN codec:
# portable C, linked by every build.
FIRMWARE_SRC := $(wildcard firmware/*.c) $(wildcard firmware/fixed/*.c) \
                $(filter-out firmware/app/board_main.c,$(wildcard firmware/app/*.c)) \
                $(wildcard firmware/can/*.c)
# Platform-independent replay code that the target build (mk/target.mk) links as well.
REPLAY_SRC   := $(wildcard hal/replay/*.c)
HOST_SIM_SRC := $(filter-out host_sim/armpose_sim.c,$(wildcard host_sim/*.c))
TEST_SUPPORT := $(wildcard tests/support/*.c)
TEST_SRC     := $(wildcard tests/test_*.c)
LIB_SRC      := $(FIRMWARE_SRC) $(REPLAY_SRC) $(HOST_SIM_SRC)

host_objs  = $(patsubst %.c,$(1)/obj/%.o,$(2))

SIM        := $(HOST)/armpose-sim
SIM_SAN    := $(SAN)/armpose-sim
BENCH      := $(HOST)/bench-estimator
TESTS      := $(patsubst tests/%.c,$(SAN)/tests/%,$(TEST_SRC))

.SECONDARY:
.DELETE_ON_ERROR:
.PHONY: all help deps test test-c test-python demo bench clean firmware-emu test-target bench-target \
        firmware flash flash-stlink
all: $(SIM)

help:
	@echo "make            build $(SIM)"
	@echo "make test       every test suite (C with ASan/UBSan, Python); ends with 'N passed, N failed'"
	@echo "make demo       simulate a 20 s fast session, replay it, print accuracy, plots in $(BUILD)/demo/"
	@echo "make bench      speed and memory figures, one 'name: value unit' per line"
	@echo "make firmware-emu  build $(EMU_ELF) (QEMU netduinoplus2), memory and stack figures"
	@echo "make test-target   emulated Cortex-M4F output against the host build's (also in make test)"
	@echo "make bench-target  Cortex-M4F instructions per step and per stage, stack (also in make bench)"
	@echo "make firmware      build $(BOARD_ELF) (+ .bin, .map) for the STM32F405 board, memory figures"
	@echo "make flash         program the board with OpenOCD through an ST-LINK"
	@echo "make flash-stlink  program the board with st-flash (erases the stored configuration)"
	@echo "make test-vcan     SocketCAN harness: frames over vcan0 in a QEMU VM (also in make test)"
	@echo "make fuzz          libFuzzer targets (clang), FUZZ_SECONDS=60 each; corpus replay in make test"
	@echo "make deps       install missing Debian packages (as root) and the .venv"
	@echo "make clean      remove $(BUILD)/"

deps:
	@scripts/install-deps.sh

# Objects depend on the flags they were built with: changing CFLAGS rebuilds them.
FLAGS_STAMP := $(BUILD)/flags-$(shell echo '$(CC) $(CPPFLAGS) $(TEST_DEFS) $(CFLAGS) $(SANITIZE)' | md5sum | cut -c1-12)
$(FLAGS_STAMP):
	@mkdir -p $(BUILD)
	@rm -f $(BUILD)/flags-*
	@touch $@

# Release build: what the benchmarks and the demo run.
$(HOST)/obj/%.o: %.c $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

# LIB_SRC goes into an archive so that a program pulls only the modules it uses: the
# application's HAL-facing modules (app_loop, settings_store) need a platform, which a
# unit test or the estimator bench does not link. Objects first, then the archive.
link_inputs = $(filter %.o,$^) $(filter %.a,$^)

$(HOST)/libarmpose.a: $(call host_objs,$(HOST),$(LIB_SRC))
	@rm -f $@
	$(AR) rcs $@ $^

$(SAN)/libarmpose.a: $(call host_objs,$(SAN),$(LIB_SRC))
	@rm -f $@
	$(AR) rcs $@ $^

$(SIM): $(call host_objs,$(HOST),host_sim/armpose_sim.c) $(HOST)/libarmpose.a
	$(CC) $(CFLAGS) $(link_inputs) -o $@ $(LDLIBS)

$(BENCH): $(call host_objs,$(HOST),tests/bench/bench_estimator.c) $(HOST)/libarmpose.a
	$(CC) $(CFLAGS) $(link_inputs) -o $@ $(LDLIBS)

# Sanitized build: what the tests run.
$(SAN)/obj/%.o: %.c $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) -Itests/support -Itests/fakes $(TEST_DEFS) $(CFLAGS) $(SANITIZE) -c $< -o $@

$(SIM_SAN): $(call host_objs,$(SAN),host_sim/armpose_sim.c) $(SAN)/libarmpose.a
	$(CC) $(CFLAGS) $(SANITIZE) $(link_inputs) -o $@ $(LDLIBS)

# A fake in tests/fakes/ stands in for one platform's implementation of a hal/*.h
# interface; only the tests that need it link it.
$(SAN)/tests/test_settings_store: $(call host_objs,$(SAN),tests/fakes/fake_hal_storage.c)
$(SAN)/tests/test_app_loop: $(call host_objs,$(SAN),tests/fakes/fake_hal_storage.c \
                             tests/fakes/fake_hal_board.c)

$(SAN)/tests/%: $(SAN)/obj/tests/%.o $(call host_objs,$(SAN),$(TEST_SUPPORT)) $(SAN)/libarmpose.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANITIZE) $(link_inputs) -o $@ -lcmocka $(LDLIBS)

test: deps
	@$(MAKE) --no-print-directory $(TESTS) $(SIM_SAN) $(SIM) $(CAN_CODEC_TOOL) $(FUZZ_REPLAY) $(SIM_STATIC)
	@tests/run-suites.sh $(TESTS) -- $(PYTHON)

demo: deps $(SIM)
	@mkdir -p $(BUILD)/demo
	$(PYENV) $(PYTHON) -m armpose.simulate --scenario fast --duration 20 --seed 1 \
	    --output $(BUILD)/demo/session.csv
	$(SIM) --input $(BUILD)/demo/session.csv --output $(BUILD)/demo/posture.csv
	$(PYENV) $(PYTHON) -m armpose.evaluate --session $(BUILD)/demo/session.csv \
	    --posture $(BUILD)/demo/posture.csv --plots $(BUILD)/demo

bench: deps $(SIM) $(BENCH)
	@$(PYENV) $(PYTHON) -m armpose.bench --sim $(SIM) --bench $(BENCH) --workdir $(BUILD)/bench
	@$(PYENV) $(PYTHON) -m armpose.busload --dbc $(CAN_DBC)
	@$(MAKE) --no-print-directory bench-target

clean:
	rm -rf $(BUILD)

include mk/target.mk
include mk/stm32f4.mk
include mk/can.mk
include mk/vcan.mk
include mk/host_static.mk
include mk/fuzz.mk

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
