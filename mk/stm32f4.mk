# The board image and the STM32F4 driver tests (see below).
#
#   make firmware      build/target/armpose.elf, .bin and .map for the STM32F405 board
#                      (hal/stm32f4/ drivers, firmware/app/board_main.c), memory figures
#   make flash         program the board through an ST-LINK with OpenOCD
#   make flash-stlink  the same with st-flash (stlink-tools); the .bin spans the
#                      configuration sectors 1-2 as 0xff, so st-flash erases the stored
#                      configuration, which OpenOCD's ELF programming leaves alone
#   build/host-san/tests/test_stm32f4_*   the drivers against fake registers (make test)
#
# Included from the Makefile; uses BUILD, SAN, CC, CPPFLAGS, TEST_DEFS, CFLAGS, SANITIZE,
# LDLIBS, FLAGS_STAMP, PYENV and FIRMWARE_SRC from the Makefile and mk/common.mk's toolchain
# and Cortex-M4F flags.

include mk/common.mk

OPENOCD     ?= openocd
ST_FLASH    ?= st-flash

STM32F4_DRIVER_SRC := hal/stm32f4/clock.c hal/stm32f4/time.c hal/stm32f4/sampling.c \
                      hal/stm32f4/can.c hal/stm32f4/watchdog.c hal/stm32f4/storage.c

# ---------------------------------------------------------------------------------------
# The board image

TARGET_BOARD := $(BUILD)/target$(ARITH_SUFFIX)
BOARD_ELF    := $(TARGET_BOARD)/armpose.elf
BOARD_BIN    := $(TARGET_BOARD)/armpose.bin
BOARD_MAIN   := firmware/app/board_main.c
BOARD_SRC    := $(FIRMWARE_SRC) $(BOARD_MAIN) hal/stm32f4/startup.c hal/stm32f4/stack_paint.c \
                $(STM32F4_DRIVER_SRC)
BOARD_OBJ    := $(patsubst %.c,$(TARGET_BOARD)/obj/%.o,$(BOARD_SRC))
BOARD_CPPFLAGS := $(CORE_INCLUDES) -Ihal/stm32f4 $(ARITH_DEFS) -MMD -MP

$(call target_unrolled,$(TARGET_BOARD)/obj): TARGET_CFLAGS += -funroll-loops

$(TARGET_BOARD)/obj/%.o: %.c mk/common.mk mk/stm32f4.mk
	@mkdir -p $(dir $@)
	$(ARM_CC) $(BOARD_CPPFLAGS) $(TARGET_CFLAGS) -c $< -o $@

$(BOARD_ELF): $(BOARD_OBJ) hal/stm32f4/stm32f405.ld
	$(ARM_CC) $(TARGET_LDFLAGS) -Wl,-Map=$(@:.elf=.map) $(BOARD_OBJ) $(TARGET_LDLIBS) -o $@

# The gap between the vector sector and the code (the configuration sectors) as erased
# flash, not zeros.
$(BOARD_BIN): $(BOARD_ELF)
	$(ARM_OBJCOPY) -O binary --gap-fill 0xff $< $@

firmware: $(BOARD_ELF) $(BOARD_BIN)
	@$(ARM_SIZE) $(BOARD_ELF)
	@$(PYENV) python3 -m armpose.target_report --elf $(BOARD_ELF) \
	    --su-dir $(TARGET_BOARD)/obj --objdump $(ARM_OBJDUMP) --size $(ARM_SIZE) \
	    --root main --root stm32f4_dma2_stream0_irq_handler \
	    --root stm32f4_can1_rx0_irq_handler

flash: $(BOARD_ELF)
	$(OPENOCD) -f interface/stlink.cfg -f target/stm32f4x.cfg \
	    -c "program $(BOARD_ELF) verify reset exit"

flash-stlink: $(BOARD_BIN)
	$(ST_FLASH) --reset write $(BOARD_BIN) 0x08000000

# ---------------------------------------------------------------------------------------
# Driver tests: tests/test_stm32f4_*.c with the drivers, both compiled against the fake
# registers of tests/stm32f4/ (force-included ahead of stm32f4_regs.h), in objects of
# their own. They link neither LIB_SRC nor TEST_SUPPORT: nothing of the firmware, and no
# other fake of the same hal/*.h functions.

STM32F4_FAKE_DIR   := $(SAN)/stm32f4-fake
STM32F4_FAKE_FLAGS := -include tests/stm32f4/fake_stm32f4.h -Itests/stm32f4 -Ihal/stm32f4
STM32F4_TEST_OBJ   := $(patsubst %.c,$(STM32F4_FAKE_DIR)/%.o,\
                        $(STM32F4_DRIVER_SRC) tests/stm32f4/fake_stm32f4.c)

$(STM32F4_FAKE_DIR)/%.o: %.c $(FLAGS_STAMP) mk/stm32f4.mk
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(STM32F4_FAKE_FLAGS) $(TEST_DEFS) $(CFLAGS) $(SANITIZE) -c $< -o $@

$(SAN)/tests/test_stm32f4_%: $(STM32F4_TEST_OBJ) $(STM32F4_FAKE_DIR)/tests/test_stm32f4_%.o
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANITIZE) $^ -o $@ -lcmocka $(LDLIBS)
