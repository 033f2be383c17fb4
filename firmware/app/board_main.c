/* The board image's entry point (hal/stm32f4/startup.c calls main after reset). */
#include "app_loop.h"
#include "armpose/calibration.h"

/* Static: the loop's state (estimator, front end, queues) is the largest object in RAM and
 * belongs in .bss, where the memory report counts it, not on the stack. */
static app_loop_t loop;
/* The calibration's windows (CALIBRATION_CAPACITY of them, about 70 KiB): in SRAM, as the
 * 64 KiB CCM cannot hold them. */
static calibration_t calibration_store;

int main(void)
{
    (void)app_loop_boot(&loop);
    app_loop_attach_calibration(&loop, &calibration_store);
    app_loop_run(&loop);
    return 0;
}
