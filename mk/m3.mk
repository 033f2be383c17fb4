# The emulated Cortex-M3 builds: the estimator on QEMU's mps2-an385, an ARMv7-M
# core without an FPU, in fixed point (ARITH=fixed) and in float compiled soft-float, so
# that `make bench` can print what each costs per 1 kHz step on such a part.
#
#   make firmware-m3   build/target-m3-fixed/armpose-m3.elf, build/target-m3-softfloat/...
#   make bench-m3      m3_fixed_* and m3_softfloat_* figures (also part of `make bench`)
#
# The images are mk/target.mk's replay program (emu/emu_replay.h over semihosting) on the
# MPS2's memory map (emu/m3/mps2_an385.ld) and counter (emu/m3/mps2_counter.h). Both use
# -O2 with the Cortex-M4F images' unrolled files, so the comparison is between arithmetics,
# not optimisation settings. Included from the Makefile; uses its BUILD, PYTHON, PYENV,
# FIXED_FIRMWARE_SRC, FLOAT_FIRMWARE_SRC and REPLAY_SRC, and mk/common.mk's toolchain.

include mk/common.mk

M3_ARCH     := -mcpu=cortex-m3 -mthumb -mfloat-abi=soft
# The arithmetic is each image's own (M3_DEFS below), not the host build's ARITH.
M3_CPPFLAGS := $(CORE_INCLUDES) -Ihal/stm32f4 -Iemu -Iemu/m3 -MMD -MP -DEMU_MACHINE_MPS2 \
               -DEMU_COUNTER_TOLERANCE=MPS2_INSTRUCTIONS_PER_COUNT
M3_CFLAGS   := $(M3_ARCH) -std=c99 -O2 -g $(TARGET_WARNINGS) \
               -ffunction-sections -fdata-sections -fstack-usage
M3_LDFLAGS  := $(M3_ARCH) -nostartfiles --specs=nano.specs -T emu/m3/mps2_an385.ld \
               -Wl,--gc-sections
M3_UNROLLED_SRC := $(TARGET_UNROLLED_SRC) firmware/fixed/fixed_cov.c firmware/fixed/fixed_ekf.c \
                   firmware/fixed/fixed_attitude.c

M3_HAL_SRC  := hal/stm32f4/startup.c hal/stm32f4/stack_paint.c emu/semihosting.c emu/emu_figure.c \
               emu/emu_platform.c emu/emu_format.c emu/emu_replay.c emu/emu_step_replay.c

M3_FIXED     := $(BUILD)/target-m3-fixed
M3_SOFTFLOAT := $(BUILD)/target-m3-softfloat
M3_FIXED_ELF         := $(M3_FIXED)/armpose-m3.elf
M3_FIXED_PROFILE_ELF := $(M3_FIXED)/armpose-m3-profile.elf
M3_SOFTFLOAT_ELF     := $(M3_SOFTFLOAT)/armpose-m3.elf
M3_SOFTFLOAT_PROFILE_ELF := $(M3_SOFTFLOAT)/armpose-m3-profile.elf

m3_objs = $(patsubst %.c,$(1)/%.o,$(2))
M3_FIXED_SRC     := $(FIXED_FIRMWARE_SRC) $(REPLAY_SRC) $(M3_HAL_SRC)
M3_SOFTFLOAT_SRC := $(FLOAT_FIRMWARE_SRC) $(REPLAY_SRC) $(M3_HAL_SRC)

$(M3_FIXED)/%.o: M3_DEFS := -DARMPOSE_ARITH_FIXED '-DEMU_FIGURE_PREFIX="m3_fixed_"' \
    '-DEMU_STEP_LABEL="fx_estimator_update, Cortex-M3, fixed point"'
$(M3_SOFTFLOAT)/%.o: M3_DEFS := '-DEMU_FIGURE_PREFIX="m3_softfloat_"' \
    '-DEMU_STEP_LABEL="estimator_update, Cortex-M3, float in soft-float"'
$(call m3_objs,$(M3_FIXED)/obj,$(M3_UNROLLED_SRC)) \
$(call m3_objs,$(M3_FIXED)/profile,$(M3_UNROLLED_SRC)) \
$(call m3_objs,$(M3_SOFTFLOAT)/obj,$(M3_UNROLLED_SRC)) \
$(call m3_objs,$(M3_SOFTFLOAT)/profile,$(M3_UNROLLED_SRC)): M3_EXTRA := -funroll-loops

# One set of pattern rules per image directory: a pattern rule with two targets would
# mean one recipe run makes both.
define m3_rules
$(1)/obj/%.o: %.c mk/m3.mk mk/common.mk
	@mkdir -p $$(dir $$@)
	$$(ARM_CC) $$(M3_CPPFLAGS) $$(M3_DEFS) $$(M3_CFLAGS) $$(M3_EXTRA) -c $$< -o $$@

# The profiling image: estimator stage hooks in the firmware objects, as mk/target.mk's.
$(1)/profile/firmware/%.o: firmware/%.c mk/m3.mk mk/common.mk emu/emu_profile.h
	@mkdir -p $$(dir $$@)
	$$(ARM_CC) $$(M3_CPPFLAGS) $$(M3_DEFS) $$(M3_CFLAGS) $$(M3_EXTRA) -include emu_profile.h -c $$< -o $$@

$(1)/profile/%.o: %.c mk/m3.mk mk/common.mk
	@mkdir -p $$(dir $$@)
	$$(ARM_CC) $$(M3_CPPFLAGS) $$(M3_DEFS) $$(M3_CFLAGS) -DEMU_PROFILE -c $$< -o $$@
endef
$(eval $(call m3_rules,$(M3_FIXED)))
$(eval $(call m3_rules,$(M3_SOFTFLOAT)))

M3_PROFILE_MAIN := emu/armpose_emu_profile.c emu/emu_frontend_bench.c
$(M3_FIXED_ELF): $(call m3_objs,$(M3_FIXED)/obj,$(M3_FIXED_SRC) emu/armpose_emu.c) \
                 emu/m3/mps2_an385.ld
$(M3_FIXED_PROFILE_ELF): $(call m3_objs,$(M3_FIXED)/profile,$(M3_FIXED_SRC) $(M3_PROFILE_MAIN)) \
                         emu/m3/mps2_an385.ld
$(M3_SOFTFLOAT_ELF): $(call m3_objs,$(M3_SOFTFLOAT)/obj,$(M3_SOFTFLOAT_SRC) emu/armpose_emu.c) \
                     emu/m3/mps2_an385.ld
$(M3_SOFTFLOAT_PROFILE_ELF): $(call m3_objs,$(M3_SOFTFLOAT)/profile,$(M3_SOFTFLOAT_SRC) \
                                     $(M3_PROFILE_MAIN)) emu/m3/mps2_an385.ld
$(M3_FIXED_ELF) $(M3_FIXED_PROFILE_ELF) $(M3_SOFTFLOAT_ELF) $(M3_SOFTFLOAT_PROFILE_ELF):
	$(ARM_CC) $(M3_LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(filter %.o,$^) $(TARGET_LDLIBS) -o $@

M3_ELFS := $(M3_FIXED_ELF) $(M3_FIXED_PROFILE_ELF) $(M3_SOFTFLOAT_ELF) $(M3_SOFTFLOAT_PROFILE_ELF)

firmware-m3: $(M3_ELFS)
	@$(ARM_SIZE) $(M3_FIXED_ELF) $(M3_SOFTFLOAT_ELF)

bench-m3: deps $(M3_ELFS)
	@$(PYENV) $(PYTHON) -m armpose.m3_bench --fixed-elf $(M3_FIXED_ELF) \
	    --fixed-profile-elf $(M3_FIXED_PROFILE_ELF) --softfloat-elf $(M3_SOFTFLOAT_ELF) \
	    --softfloat-profile-elf $(M3_SOFTFLOAT_PROFILE_ELF) --workdir $(BUILD)/bench
