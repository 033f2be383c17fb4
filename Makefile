# armpose: one entry point for building, testing, benchmarking and the demo.
# Everything is built out of tree under $(BUILD) (build/):
#   host/                  release build: armpose-sim, bench-estimator (benchmarks, demo)
#   host-san/              ASan + UBSan build: the cmocka suites, armpose-sim, fuzz replays
#   host-fixed/, -san/     the same with the fixed-point estimator (ARITH=fixed)
#   target/                the STM32F405 board image (mk/stm32f4.mk)
#   target-emu/            the emulated Cortex-M4F images (mk/target.mk)
#   target-m3-fixed/, target-m3-softfloat/
#                          the emulated Cortex-M3 images (mk/m3.mk)
#   host-static/           the static armpose-sim for the SocketCAN VM (mk/host_static.mk)
#   vcan/                  the VM's kernel, initramfs and logs (mk/vcan.mk)
#   fuzz/, fuzz-fixed/     the clang libFuzzer builds (mk/fuzz.mk)
#   bench/, demo/          what make bench and make demo write

BUILD      ?= build
include mk/common.mk
# The estimator's arithmetic, chosen at compile time: float (the default, for parts with an
# FPU) or fixed (firmware/fixed/, for Cortex-M0+/M3 parts without one). Each has its own
# build directories; `make test` builds and tests both.
ARITH      ?= float
# The sanitized builds also count every clamped fixed-point result (fixed_point.h).
SAN_DEFS   := -DFX_COUNT_SATURATIONS
ifeq ($(ARITH),float)
ARITH_SUFFIX :=
ARITH_DEFS   :=
else ifeq ($(ARITH),fixed)
ARITH_SUFFIX := -fixed
ARITH_DEFS   := -DARMPOSE_ARITH_FIXED
else
$(error ARITH must be float or fixed, not '$(ARITH)')
endif
HOST       := $(BUILD)/host$(ARITH_SUFFIX)
SAN        := $(BUILD)/host$(ARITH_SUFFIX)-san
PYTHON     := .venv/bin/python
PYENV      := PYTHONPATH=scripts

CC         ?= cc
WARNINGS   := -Wall -Wextra -Wpedantic -Wshadow -Wdouble-promotion -Wconversion \
              -Wstrict-prototypes -Wmissing-prototypes -Werror
# The host's platform folders after the common include path (mk/common.mk).
CPPFLAGS   := $(CORE_INCLUDES) -Ihal/host -Ihost_sim $(ARITH_DEFS) -MMD -MP
TEST_DEFS  := -DTEST_SOURCE_DIR=\"$(CURDIR)/tests\"
CFLAGS     := -std=c99 -O3 -fno-math-errno -g $(WARNINGS)
# The release build (benchmarks, demo, the VM's static simulator) is optimised across files:
# the estimator's small vector and quaternion helpers are then inlined where they are used.
RELEASE_CFLAGS := $(CFLAGS) -flto=auto
# An archive of LTO objects needs the compiler's own archiver to be indexed.
RELEASE_AR := $(if $(findstring clang,$(CC)),llvm-ar,gcc-ar)
SANITIZE   := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
LDLIBS     := -lm

# The estimator core, the board application (without the board's main) and the CAN codec:
# portable C, linked by every build. The fixed-point core is in both (its unit tests run in
# the float build too); what differs is which file implements estimator.h.
ESTIMATOR_FLOAT := firmware/estimator.c
ESTIMATOR_FIXED := firmware/fixed/estimator_on_fixed.c
FIRMWARE_COMMON := $(filter-out $(ESTIMATOR_FLOAT) $(ESTIMATOR_FIXED), \
                   $(wildcard firmware/*.c) $(wildcard firmware/fixed/*.c) \
                   $(filter-out firmware/app/board_main.c,$(wildcard firmware/app/*.c)) \
                   $(wildcard firmware/can/*.c) $(wildcard firmware/can/generated/*.c))
FLOAT_FIRMWARE_SRC := $(FIRMWARE_COMMON) $(ESTIMATOR_FLOAT)
FIXED_FIRMWARE_SRC := $(FIRMWARE_COMMON) $(ESTIMATOR_FIXED)
FIRMWARE_SRC := $(if $(ARITH_DEFS),$(FIXED_FIRMWARE_SRC),$(FLOAT_FIRMWARE_SRC))
# Platform-independent replay code that the target build (mk/target.mk) links as well.
REPLAY_SRC   := $(wildcard replay/*.c)
# armpose-sim's own files (its main, command line and outputs), linked as objects; the
# rest of host_sim/ goes into the library, for the tests and fuzz targets of its parsers.
SIM_SRC      := host_sim/armpose_sim.c host_sim/sim_options.c host_sim/sim_output.c
HOST_SIM_SRC := $(filter-out $(SIM_SRC),$(wildcard host_sim/*.c))
# The host's HAL port: armpose-sim's board modes link it, the unit tests link fakes instead.
HOST_HAL_SRC := $(wildcard hal/host/*.c)
# The estimator.h suite looks inside an estimator through the probe of the build's arithmetic.
TEST_SUPPORT := $(filter-out tests/support/estimator_probe_%.c,$(wildcard tests/support/*.c)) \
                tests/support/estimator_probe_$(ARITH).c
TEST_SRC     := $(wildcard tests/test_*.c)
LIB_SRC      := $(FIRMWARE_SRC) $(REPLAY_SRC) $(HOST_SIM_SRC)

host_objs  = $(patsubst %.c,$(1)/obj/%.o,$(2))

SIM        := $(HOST)/armpose-sim
SIM_SAN    := $(SAN)/armpose-sim
BENCH      := $(HOST)/bench-estimator
TESTS      := $(patsubst tests/%.c,$(SAN)/tests/%,$(TEST_SRC))
# The black-box estimator.h suite again, over the fixed-point estimator (make test, check).
FIXED_ESTIMATOR_TESTS := $(BUILD)/host-fixed-san/tests/test_estimator

.SECONDARY:
.DELETE_ON_ERROR:
.PHONY: all help deps venv check check-results test demo accuracy calibration-accuracy bench clean firmware-emu test-target bench-target \
        firmware flash flash-stlink firmware-m3 bench-m3
all: $(SIM)

help:
	@echo "make            build $(SIM)"
	@echo "make check      the quick tier: C suites and host-only Python tests; no root, QEMU or VM"
	@echo "make check-results  clang: every result armpose/check_result.h marks is used (in check)"
	@echo "make test       every test suite (C with ASan/UBSan, Python, emulated, VM); 'N passed, N failed'"
	@echo "make demo       simulate a 20 s fast session, replay it, print accuracy, plots in $(BUILD)/demo/"
	@echo "make bench      speed and memory figures, one 'name: value unit' per line"
	@echo "make accuracy   the accuracy tables of docs/benchmarks.md (seeds 1-5, worst; float, fixed)"
	@echo "make calibration-accuracy  calibration errors and calibrated tracking, 12 patients"
	@echo "make firmware-emu  build $(EMU_ELF) (QEMU netduinoplus2), memory and stack figures"
	@echo "make test-target   emulated Cortex-M4F output against the host build's (also in make test)"
	@echo "make bench-target  Cortex-M4F instructions per step and per stage, stack (also in make bench)"
	@echo "make firmware-m3   the Cortex-M3 images (QEMU mps2-an385): fixed point and soft-float"
	@echo "make bench-m3      Cortex-M3 instructions per step, fixed point against soft-float (in make bench)"
	@echo "make ARITH=fixed   the host build with the fixed-point estimator, in $(BUILD)/host-fixed/"
	@echo "make firmware      build $(BOARD_ELF) (+ .bin, .map) for the STM32F405 board, memory figures"
	@echo "make flash         program the board with OpenOCD through an ST-LINK"
	@echo "make flash-stlink  program the board with st-flash (erases the stored configuration)"
	@echo "make test-vcan     SocketCAN harness: frames over vcan0 in a QEMU VM (also in make test)"
	@echo "make fuzz          libFuzzer targets (clang), FUZZ_SECONDS=60 each; corpus replay in make test"
	@echo "make deps       install missing Debian packages (as root) and the .venv"
	@echo "make clean      remove $(BUILD)/"

deps:
	@scripts/install-deps.sh

venv:
	@scripts/install-deps.sh --venv-only

# Objects depend on the flags they were built with: changing CFLAGS rebuilds them. The stamp
# is made while the Makefile is read: under .SECONDARY a stamp that only a rule makes counts
# as an intermediate file, and a missing one would rebuild nothing.
FLAGS_STAMP := $(BUILD)/flags-$(ARITH)-$(shell echo '$(CC) $(CPPFLAGS) $(TEST_DEFS) $(SAN_DEFS) $(RELEASE_CFLAGS) $(SANITIZE)' | md5sum | cut -c1-12)
$(shell test -f $(FLAGS_STAMP) || { mkdir -p $(BUILD) && rm -f $(BUILD)/flags-$(ARITH)-* && touch $(FLAGS_STAMP); })
# Again if it is gone since (make clean all).
$(FLAGS_STAMP):
	@mkdir -p $(@D) && touch $@

# Release build: what the benchmarks and the demo run.
$(HOST)/obj/%.o: %.c $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(RELEASE_CFLAGS) -c $< -o $@

# LIB_SRC goes into an archive so that a program pulls only the modules it uses: the
# application's HAL-facing modules (app_loop, settings_store) need a platform, which a
# unit test or the estimator bench does not link. Objects first, then the archive.
link_inputs = $(filter %.o,$^) $(filter %.a,$^)

$(HOST)/libarmpose.a: $(call host_objs,$(HOST),$(LIB_SRC))
	@rm -f $@
	$(RELEASE_AR) rcs $@ $^

$(SAN)/libarmpose.a: $(call host_objs,$(SAN),$(LIB_SRC))
	@rm -f $@
	$(AR) rcs $@ $^

$(SIM): $(call host_objs,$(HOST),$(SIM_SRC)) $(HOST)/libarmpose.a
	$(CC) $(RELEASE_CFLAGS) $(link_inputs) -o $@ $(LDLIBS)

$(BENCH): $(call host_objs,$(HOST),tests/bench/bench_estimator.c) $(HOST)/libarmpose.a
	$(CC) $(RELEASE_CFLAGS) $(link_inputs) -o $@ $(LDLIBS)

# Sanitized build: what the tests run.
$(SAN)/obj/%.o: %.c $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(TEST_INCLUDES) $(TEST_DEFS) $(SAN_DEFS) $(CFLAGS) $(SANITIZE) -c $< -o $@

$(SIM_SAN): $(call host_objs,$(SAN),$(SIM_SRC)) $(SAN)/libarmpose.a
	$(CC) $(CFLAGS) $(SANITIZE) $(link_inputs) -o $@ $(LDLIBS)

# A fake in tests/fakes/ stands in for one platform's implementation of a hal/*.h
# interface; only the tests that need it link it.
$(SAN)/tests/test_settings_store: $(call host_objs,$(SAN),tests/fakes/fake_hal_storage.c)
$(SAN)/tests/test_app_loop: $(call host_objs,$(SAN),tests/fakes/fake_hal_storage.c \
                             tests/fakes/fake_hal_board.c)

$(SAN)/tests/%: $(SAN)/obj/tests/%.o $(call host_objs,$(SAN),$(TEST_SUPPORT)) $(SAN)/libarmpose.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANITIZE) $(link_inputs) -o $@ -lcmocka $(LDLIBS)

# One `make test` covers both arithmetics (the fixed build's suites run from the float
# build's tree): ARITH=fixed would compile the float build's white-box tests against it.
test: deps
ifneq ($(ARITH),float)
	$(error make test covers both builds: run it without ARITH=$(ARITH))
endif
	@$(MAKE) --no-print-directory $(TESTS) $(SIM_SAN) $(SIM) $(CAN_CODEC_TOOL) $(FUZZ_REPLAY) $(SIM_STATIC) \
	    $(M3_FIXED_ELF) $(M3_SOFTFLOAT_ELF)
	@$(MAKE) --no-print-directory ARITH=fixed $(BUILD)/host-fixed-san/armpose-sim \
	    $(FIXED_ESTIMATOR_TESTS)
	@tests/run-suites.sh $(TESTS) $(FIXED_ESTIMATOR_TESTS) -- $(PYTHON)

# The quick tier: what gcc, cmocka and python3 can run on any Linux box (the .venv comes from
# PyPI): the C suites under the sanitizers, two at a time, and the Python tests that need
# neither a cross toolchain, QEMU, a VM nor minutes of simulated sessions.
CHECK_PYTEST := $(addprefix tests/python/,test_session.py test_evaluate.py test_busload.py \
                  test_can_codec.py test_can_codegen.py test_can_tools.py test_docs.py \
                  test_armpose_sim_cli.py test_armpose_sim_files.py test_hostile_sessions.py \
                  test_fuzz_corpus.py test_armpose_sim_can_file.py test_simulate.py \
                  test_check_results.py test_format.py test_core_drop_in.py)

check: venv
	@$(MAKE) --no-print-directory $(TESTS) $(SIM_SAN) $(SIM) $(CAN_CODEC_TOOL) $(FUZZ_REPLAY)
	@$(MAKE) --no-print-directory ARITH=fixed $(BUILD)/host-fixed-san/armpose-sim \
	    $(FIXED_ESTIMATOR_TESTS)
	@JOBS=2 tests/run-suites.sh $(TESTS) $(FIXED_ESTIMATOR_TESTS) -- $(PYTHON) $(CHECK_PYTEST)

# The results that must be looked at (armpose/check_result.h), as clang sees them: the host
# build's code in both arithmetics, the tests, the fuzz harnesses and the STM32F4 drivers over
# their fake registers, compiled for syntax only with that one warning, an error.
CHECK_RESULTS_CC    ?= clang
CHECK_RESULTS_FLAGS := -std=c99 -fsyntax-only -Wno-everything -Werror=unused-result \
                       $(filter-out -MMD -MP $(ARITH_DEFS),$(CPPFLAGS)) $(TEST_INCLUDES) $(TEST_DEFS)
CHECK_RESULTS_SRC   := $(FLOAT_FIRMWARE_SRC) $(REPLAY_SRC) $(HOST_SIM_SRC) $(HOST_HAL_SRC) \
                       $(SIM_SRC) $(filter-out tests/test_stm32f4_%,$(TEST_SRC)) \
                       $(wildcard tests/support/*.c tests/fakes/*.c tests/fuzz/*.c tests/can/*.c \
                                  tests/bench/*.c)

check-results:
	@$(CHECK_RESULTS_CC) $(CHECK_RESULTS_FLAGS) $(filter-out tests/support/estimator_probe_fixed.c,\
	    $(CHECK_RESULTS_SRC))
	@$(CHECK_RESULTS_CC) $(CHECK_RESULTS_FLAGS) -DARMPOSE_ARITH_FIXED $(ESTIMATOR_FIXED) \
	    tests/test_estimator.c tests/support/estimator_probe_fixed.c
	@$(CHECK_RESULTS_CC) $(CHECK_RESULTS_FLAGS) $(STM32F4_FAKE_FLAGS) $(STM32F4_DRIVER_SRC) \
	    $(wildcard tests/test_stm32f4_*.c) tests/stm32f4/fake_stm32f4.c
	@echo "check-results: every marked result is used or cast to void"

demo: deps $(SIM)
	@mkdir -p $(BUILD)/demo
	$(PYENV) $(PYTHON) -m armpose.simulate --scenario fast --duration 20 --seed 1 \
	    --output $(BUILD)/demo/session.csv
	$(SIM) --input $(BUILD)/demo/session.csv --output $(BUILD)/demo/posture.csv
	$(PYENV) $(PYTHON) -m armpose.evaluate --session $(BUILD)/demo/session.csv \
	    --posture $(BUILD)/demo/posture.csv --plots $(BUILD)/demo
	$(PYENV) $(PYTHON) -m armpose.patient_demo --sim $(SIM) --workdir $(BUILD)/demo
	$(PYENV) $(PYTHON) -m armpose.candump robot-log --session $(BUILD)/demo/session.csv \
	    --output $(BUILD)/demo/robot.log
	$(SIM) --adc-replay $(BUILD)/demo/session.csv --can-in $(BUILD)/demo/robot.log \
	    --can-out $(BUILD)/demo/board.log
	$(PYENV) $(PYTHON) -m armpose.monitor --log $(BUILD)/demo/robot.log --log $(BUILD)/demo/board.log \
	    --side left --mcap $(BUILD)/demo/demo.mcap --quiet
	$(PYENV) $(PYTHON) -m armpose.clinical $(BUILD)/demo/posture.csv --side left \
	    --output $(BUILD)/demo/clinical.csv
	$(PYENV) $(PYTHON) -m armpose.opensim --posture $(BUILD)/demo/posture.csv --side left \
	    --model $(BUILD)/demo/arm.osim --motion $(BUILD)/demo/arm.mot
	$(PYENV) $(PYTHON) -m armpose.opensim --posture $(BUILD)/demo/patient_fast_calibrated.csv \
	    --calibration $(BUILD)/demo/patient_calibration.json --side left \
	    --model $(BUILD)/demo/patient.osim --motion $(BUILD)/demo/patient_fast.mot
	$(PYENV) $(PYTHON) -m armpose.report $(BUILD)/demo/session.csv $(BUILD)/demo/posture.csv \
	    --side left --output $(BUILD)/demo/report.html
	@echo "demo outputs (left arm: the simulator's +y is the patient's left, docs/clinical.md):"
	@echo "  OpenSim model   $(BUILD)/demo/arm.osim (calibrated patient: $(BUILD)/demo/patient.osim)"
	@echo "  OpenSim motion  $(BUILD)/demo/arm.mot ($(BUILD)/demo/patient_fast.mot)"
	@echo "  MCAP recording  $(BUILD)/demo/demo.mcap (open in Foxglove)"
	@echo "  clinical angles $(BUILD)/demo/clinical.csv"
	@echo "  session report  $(BUILD)/demo/report.html"

# The accuracy tables of docs/benchmarks.md: five seeds of each scenario, worst of them, and
# the fixed-point build against the float one on the default sessions.
accuracy: deps $(SIM)
	@$(MAKE) --no-print-directory ARITH=fixed $(BUILD)/host-fixed/armpose-sim
	@$(PYENV) $(PYTHON) -m armpose.accuracy --sim $(SIM) --fixed-sim $(BUILD)/host-fixed/armpose-sim

# The calibration on twelve simulated patients: each parameter's error, then the calibrated
# tracking (docs/calibration.md).
calibration-accuracy: deps $(SIM)
	@$(PYENV) $(PYTHON) -m armpose.calibration_accuracy --sim $(SIM)

bench: deps $(SIM) $(BENCH)
	@$(PYENV) $(PYTHON) -m armpose.bench --sim $(SIM) --bench $(BENCH) --workdir $(BUILD)/bench
	@$(PYENV) $(PYTHON) -m armpose.busload --dbc $(CAN_DBC)
	@$(MAKE) --no-print-directory bench-target bench-m3

clean:
	rm -rf $(BUILD)

# In any order: each reads only the variables above and mk/common.mk, which it includes.
include mk/can.mk
include mk/fuzz.mk
include mk/host_static.mk
include mk/m3.mk
include mk/stm32f4.mk
include mk/target.mk
include mk/vcan.mk

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
