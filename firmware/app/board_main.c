/* The board image's entry point (hal/stm32f4/startup.c calls main after reset). */
#include "app_loop.h"

/* Static: the loop's state (estimator, front end, queues) is the largest object in RAM and
 * belongs in .bss, where the memory report counts it, not on the stack. */
static app_loop_t loop;

int main(void)
{
    (void)app_loop_boot(&loop);
    app_loop_run(&loop);
    return 0;
}
