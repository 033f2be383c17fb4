# The emulated Cortex-M4F build: the firmware core on QEMU's
# netduinoplus2 (STM32F405), fed from the host through semihosting (emu/), started by
# hal/stm32f4/ (vector table, reset handler, linker script, painted stack).
#
#   make firmware-emu   build/target-emu/armpose-emu.elf (+ .map), memory and stack figures
#   make test-target    tests/python/test_target.py: emulated output against the host's
#   make bench-target   m4f_* instruction and stack figures (also part of `make bench`),
#                       the estimator's step and one whole frame of the board loop
#
# Included from the Makefile; uses its BUILD, HOST, SIM, PYTHON, PYENV, FIRMWARE_SRC and
# REPLAY_SRC (replay/: the session reader and its number text, shared with the host build),
# and mk/common.mk's toolchain and Cortex-M4F flags.

include mk/common.mk

TARGET_EMU := $(BUILD)/target-emu$(ARITH_SUFFIX)
EMU_ELF    := $(TARGET_EMU)/armpose-emu.elf
EMU_PROFILE_ELF := $(TARGET_EMU)/armpose-emu-profile.elf
EMU_BOARD_ELF   := $(TARGET_EMU)/armpose-emu-board.elf
EMU_CALIBRATION_ELF := $(TARGET_EMU)/armpose-emu-calibration.elf
EMU_BOARD_CALIBRATION_ELF := $(TARGET_EMU)/armpose-emu-board-calibration.elf

# The STM32F405's flags (mk/common.mk) with the emulator's headers.
TARGET_CPPFLAGS := $(CORE_INCLUDES) -Ihal/stm32f4 -Iemu $(ARITH_DEFS) -MMD -MP

# QEMU itself (netduinoplus2, -icount shift=0, semihosting, a timeout) is started by
# scripts/armpose/emu.py; QEMU_ARM in the environment names another binary.

# The port's start-up and the semihosting harness; with the firmware and the replay code, what
# every image links (EMU_BASE_OBJ).
EMU_HAL_SRC := hal/stm32f4/startup.c hal/stm32f4/stack_paint.c emu/semihosting.c emu/emu_figure.c \
               emu/emu_platform.c emu/emu_format.c
EMU_BASE_OBJ := $(patsubst %.c,$(TARGET_EMU)/obj/%.o,$(FIRMWARE_SRC) $(REPLAY_SRC) $(EMU_HAL_SRC))
# The replay program (emu/emu_replay.h) that the plain, profiling and board bench images run,
# each with its own main.
EMU_REPLAY_SRC := emu/emu_replay.c emu/emu_step_replay.c
EMU_OBJ := $(EMU_BASE_OBJ) $(patsubst %.c,$(TARGET_EMU)/obj/%.o,$(EMU_REPLAY_SRC) emu/armpose_emu.c)
# The profiling build: every object with estimator.c's stage hook defined, and the step
# replay with the stage bookkeeping around the step.
EMU_PROFILE_SRC := $(FIRMWARE_SRC) $(REPLAY_SRC) $(EMU_HAL_SRC) $(EMU_REPLAY_SRC) \
                   emu/armpose_emu_profile.c emu/emu_frontend_bench.c
EMU_PROFILE_OBJ := $(patsubst %.c,$(TARGET_EMU)/profile/%.o,$(EMU_PROFILE_SRC))
# The board bench: the plain image's objects, so app_step is the code the plain image runs,
# with --adc --bench and its bench code. An image of its own, so that the plain one and its
# figures do not carry the bench.
EMU_BOARD_OBJ := $(EMU_BASE_OBJ) \
                 $(patsubst %.c,$(TARGET_EMU)/obj/%.o,$(EMU_REPLAY_SRC) emu/armpose_emu_board.c \
                                                      emu/emu_board_bench.c)

# The calibration bench: its own main (emu/emu_calibration_bench.c) over the plain
# image's objects, so the fit is the code a board runs; the 67 KB store stays out of the
# other images.
EMU_CALIBRATION_OBJ := $(EMU_BASE_OBJ) $(TARGET_EMU)/obj/emu/emu_calibration_bench.o
# The board's calibration end to end: the application, its calibration state and the
# settings store over a RAM flash (emu/emu_board_calibration.c).
EMU_BOARD_CALIBRATION_OBJ := $(EMU_BASE_OBJ) $(TARGET_EMU)/obj/emu/emu_board_calibration.o

$(call target_unrolled,$(TARGET_EMU)/obj) $(call target_unrolled,$(TARGET_EMU)/profile): \
    TARGET_CFLAGS += -funroll-loops

$(TARGET_EMU)/obj/%.o: %.c mk/target.mk mk/common.mk
	@mkdir -p $(dir $@)
	$(ARM_CC) $(TARGET_CPPFLAGS) $(TARGET_CFLAGS) -c $< -o $@

$(TARGET_EMU)/profile/firmware/%.o: firmware/%.c mk/target.mk mk/common.mk emu/emu_profile.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(TARGET_CPPFLAGS) $(TARGET_CFLAGS) -include emu_profile.h -c $< -o $@

# Everything else of the profiling image (the port, the harness, the replay code): the
# firmware rule above has the shorter stem and wins for firmware/.
$(TARGET_EMU)/profile/%.o: %.c mk/target.mk mk/common.mk
	@mkdir -p $(dir $@)
	$(ARM_CC) $(TARGET_CPPFLAGS) $(TARGET_CFLAGS) -DEMU_PROFILE -c $< -o $@

$(EMU_ELF): $(EMU_OBJ) hal/stm32f4/stm32f405.ld
$(EMU_PROFILE_ELF): $(EMU_PROFILE_OBJ) hal/stm32f4/stm32f405.ld
$(EMU_BOARD_ELF): $(EMU_BOARD_OBJ) hal/stm32f4/stm32f405.ld
$(EMU_CALIBRATION_ELF): $(EMU_CALIBRATION_OBJ) hal/stm32f4/stm32f405.ld
$(EMU_BOARD_CALIBRATION_ELF): $(EMU_BOARD_CALIBRATION_OBJ) hal/stm32f4/stm32f405.ld
$(EMU_ELF) $(EMU_PROFILE_ELF) $(EMU_BOARD_ELF) $(EMU_CALIBRATION_ELF) $(EMU_BOARD_CALIBRATION_ELF):
	$(ARM_CC) $(TARGET_LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(filter %.o,$^) $(TARGET_LDLIBS) -o $@

# Memory (flash, static RAM, reserved stack) and the worst stack of the 1 kHz path from the
# -fstack-usage files over the image's call graph.
firmware-emu: $(EMU_ELF) $(EMU_PROFILE_ELF) $(EMU_BOARD_ELF)
	@$(ARM_SIZE) $(EMU_ELF)
	@$(PYENV) python3 -m armpose.target_report --elf $(EMU_ELF) \
	    --su-dir $(TARGET_EMU)/obj --objdump $(ARM_OBJDUMP) --size $(ARM_SIZE) \
	    --root estimator_update

# The comparison is a pytest file so that it counts in `make test`'s summary.
test-target: deps $(EMU_ELF) $(EMU_CALIBRATION_ELF) $(EMU_BOARD_CALIBRATION_ELF) $(SIM) $(SIM_SAN)
	$(PYENV) $(PYTHON) -m pytest tests/python/test_target.py tests/python/test_target_calibration.py \
	    tests/python/test_target_board_calibration.py -q -p no:cacheprovider

bench-target: deps $(EMU_ELF) $(EMU_PROFILE_ELF) $(EMU_BOARD_ELF) $(EMU_CALIBRATION_ELF)
	@$(PYENV) $(PYTHON) -m armpose.target_bench --elf $(EMU_ELF) \
	    --profile-elf $(EMU_PROFILE_ELF) --board-elf $(EMU_BOARD_ELF) \
	    --calibration-elf $(EMU_CALIBRATION_ELF) --su-dir $(TARGET_EMU)/obj \
	    --objdump $(ARM_OBJDUMP) --size $(ARM_SIZE) --workdir $(BUILD)/bench
