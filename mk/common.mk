# What the builds share, defined once: the portable code's include path, the cross
# toolchain and the Cortex-M flags. The Makefile and every mk/*.mk that uses any of it
# include this file themselves (it is guarded), so no mk file needs another read first.

ifndef ARMPOSE_COMMON_MK
ARMPOSE_COMMON_MK := 1

# Every build's include path starts here: the estimator core's headers (both arithmetics,
# included as "armpose/..." so that the core drops into another firmware without a name
# clash), the board application, the CAN layer, the HAL contracts and the replay code. Each
# build adds its platform's folders (hal/host and host_sim, hal/stm32f4, emu, emu/m3); no
# header name occurs twice across them, so the order is free.
CORE_INCLUDES := -Ifirmware/include -Ifirmware/app -Ifirmware/can -Ihal -Ireplay
# The unit tests' and fuzz harnesses' helpers and the HAL fakes.
TEST_INCLUDES := -Itests/support -Itests/fakes

ARM_CC      ?= arm-none-eabi-gcc
ARM_SIZE    ?= arm-none-eabi-size
ARM_OBJDUMP ?= arm-none-eabi-objdump
ARM_OBJCOPY ?= arm-none-eabi-objcopy

# The STM32F405 (Cortex-M4F) of the board and of the emulated images. -fno-math-errno as on
# the host: sqrtf becomes the VSQRT instruction, and nothing reads errno. -std=c99 (not
# gnu99) also means -ffp-contract=off: no fused multiply-adds, so the float arithmetic
# rounds exactly as on the host; only libm differs.
TARGET_ARCH     := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
TARGET_WARNINGS := -Wall -Wextra -Wdouble-promotion -Wconversion -Wshadow \
                   -Wstrict-prototypes -Wmissing-prototypes -Werror
TARGET_CFLAGS   := $(TARGET_ARCH) -std=c99 -O2 -g -fno-math-errno $(TARGET_WARNINGS) \
                   -ffunction-sections -fdata-sections -fstack-usage
TARGET_LDFLAGS  := $(TARGET_ARCH) -nostartfiles --specs=nano.specs \
                   -T hal/stm32f4/stm32f405.ld -Wl,--gc-sections
TARGET_LDLIBS   := -lm -lc -lgcc
# The matrix loops of the filter and the fit have fixed, small trip counts: unrolled, the
# step takes ~30% fewer instructions for a few KiB of flash. Unrolling reorders no float
# operation, so the results stay bit for bit the host's. Applied per object by each image's
# rules (mk/target.mk, mk/stm32f4.mk, mk/m3.mk), so the rest of an image keeps -O2's size.
TARGET_UNROLLED_SRC := firmware/ekf.c firmware/attitude_gauss_newton.c firmware/sensor_frontend.c
target_unrolled = $(patsubst %.c,$(1)/%.o,$(TARGET_UNROLLED_SRC))

endif
