/* armpose-emu's plain image (emu_replay.h): the estimator step counted on the SI replay. The
 * Cortex-M4F's armpose-emu.elf and the Cortex-M3's armpose-m3.elf (mk/m3.mk) are this
 * program. */
#include "emu_replay.h"
#include "emu_step_replay.h"

int main(void)
{
    static const emu_replay_image_t image = {
        .si_mode = SESSION_MODE_SI,
        .replay_si = emu_step_replay,
        .print_si_bench = emu_step_print_bench,
    };
    return emu_replay_main(&image);
}
