/* armpose-emu's plain image (emu_replay.h): the estimator step counted on the SI replay. The
 * Cortex-M4F's armpose-emu.elf and the Cortex-M3's images (mk/m3.mk) are this program. */
#include "emu_replay.h"
#include "emu_step_replay.h"

int main(void)
{
    static const emu_replay_image_t image = {SESSION_MODE_SI, emu_step_replay, emu_step_print_bench,
                                             NULL, NULL};
    return emu_replay_main(&image);
}
