/* The calibration's cost on the emulated Cortex-M4F (make bench-target):
 *
 *   armpose-emu-calibration.elf --input SESSION.csv
 *
 * Every row of the session (SI columns) goes through calibration_add, each call counted;
 * then calibration_solve_ticking, counted whole. Prints `m4f_calibration_*: value unit`
 * lines: instructions per collected sample (mean, max), the fit's instructions and the
 * passes over the windows it made, the total, the store's size, and the verdict.
 *
 * The fit runs for longer than TIM2's 32 bits count (4.3e9 instructions is 26 s of a
 * 168 MHz core), so TIM5 runs alongside with a prescaler of 16 and says how often TIM2
 * wrapped (emu_counter.h: both timers count at 1 GHz under -icount shift=0, one count per
 * instruction before the prescaler).
 *
 * Exit status: 0; 1 a data error; 2 usage; 4 the counter does not count instructions. */
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "armpose/calibration.h"
#include "emu_counter.h"
#include "emu_figure.h"
#include "emu_stat.h"
#include "semihosting.h"
#include "session_sample.h"

#define EMU_TIM5_BASE 0x40000C00u
#define EMU_TIM5_CR1 (*(volatile uint32_t *)(EMU_TIM5_BASE + 0x00u))
#define EMU_TIM5_EGR (*(volatile uint32_t *)(EMU_TIM5_BASE + 0x14u))
#define EMU_TIM5_CNT (*(volatile uint32_t *)(EMU_TIM5_BASE + 0x24u))
#define EMU_TIM5_PSC (*(volatile uint32_t *)(EMU_TIM5_BASE + 0x28u))
#define EMU_TIM5_ARR (*(volatile uint32_t *)(EMU_TIM5_BASE + 0x2Cu))
#define COARSE_SHIFT 4u

#define PATH_MAX_LENGTH 512u

static calibration_t calibration;
static session_stream_t session;

static uint32_t passes;

static void count_pass(void *context)
{
    (void)context;
    passes++;
}

/* "--input PATH" from the semihosting command line. */
static bool input_path(char *path)
{
    static char cmdline[PATH_MAX_LENGTH + 64u];
    const char *p;
    size_t length;
    if (!sh_get_cmdline(cmdline, sizeof cmdline)) {
        return false;
    }
    p = strstr(cmdline, "--input ");
    if (p == NULL) {
        return false;
    }
    p += strlen("--input ");
    length = strcspn(p, " ");
    if (length == 0u || length >= PATH_MAX_LENGTH) {
        return false;
    }
    memcpy(path, p, length);
    path[length] = '\0';
    return true;
}

int main(void)
{
    char path[PATH_MAX_LENGTH];
    estimator_config_t nominal;
    calibration_result_t result;
    emu_stat_t add = {0};
    session_values_t row;
    session_status_t status;
    double previous_t = 0.0;
    uint32_t rows = 0, fine_start, coarse_start, fine, coarse;
    uint64_t solve, collect = 0;
    int32_t input;

    if (!input_path(path)) {
        sh_puts_stderr("usage: --input SESSION.csv\n");
        return 2;
    }
    emu_counter_start();
    EMU_TIM5_PSC = (1u << COARSE_SHIFT) - 1u;
    EMU_TIM5_ARR = 0xFFFFFFFFu;
    EMU_TIM5_EGR = 1u;
    EMU_TIM5_CR1 = 1u;
    {
        /* Counts one per instruction, or the figures would mean nothing. */
        uint32_t t0 = emu_counter_read();
        uint32_t t1 = emu_counter_read();
        if (t1 - t0 > 16u) {
            sh_puts_stderr("the counter does not count instructions: run QEMU with -icount "
                           "shift=0\n");
            return 4;
        }
    }
    estimator_config_default(&nominal);
    (void)calibration_initialise(&calibration, &nominal);
    input = sh_open(path, SH_MODE_READ_BINARY);
    if (input < 0 || emu_open_session(&session, &input, path, SESSION_MODE_SI) != SESSION_OK) {
        sh_puts_stderr(input < 0 ? "cannot open the session\n"
                                 : session_stream_error(&session)->message);
        sh_puts_stderr("\n");
        return 1;
    }
    while ((status = session_stream_next(&session, &row)) == SESSION_OK) {
        const double *v = row.value;
        estimator_sample_t sample;
        uint32_t start;
        session_sample_from_row(&row, &sample);
        if (rows > 0u) {
            sample.dt_s = (float)(v[SESSION_COL_T] - previous_t);
        }
        previous_t = v[SESSION_COL_T];
        start = emu_counter_read();
        (void)calibration_add(&calibration, &sample);
        {
            uint32_t spent = emu_counter_read() - start;
            emu_stat_add(&add, spent);
            collect += spent;
        }
        rows++;
    }
    (void)sh_close(input);
    if (status != SESSION_END) {
        sh_puts_stderr(session_stream_error(&session)->message);
        sh_puts_stderr("\n");
        return 1;
    }

    coarse_start = EMU_TIM5_CNT;
    fine_start = emu_counter_read();
    calibration_solve_ticking(&calibration, &result, count_pass, NULL);
    fine = emu_counter_read() - fine_start;
    coarse = EMU_TIM5_CNT - coarse_start;
    {
        /* The whole count is fine + k 2^32 with k the wraps the coarse count implies. */
        uint64_t rough = (uint64_t)coarse << COARSE_SHIFT;
        uint64_t wraps = (rough + (1ull << 31) - fine) >> 32;
        solve = (uint64_t)fine + (wraps << 32);
    }

    emu_figure("m4f_calibration_add_instructions_mean", (int64_t)emu_stat_mean(&add),
               "instructions per collected sample");
    emu_figure("m4f_calibration_add_instructions_max", add.max, "instructions");
    emu_figure("m4f_calibration_solve_instructions", (int64_t)solve,
               "instructions (the fit, once)");
    emu_figure("m4f_calibration_solve_passes", passes, "passes over the windows");
    emu_figure("m4f_calibration_total_instructions", (int64_t)(collect + solve),
               "instructions (every sample collected, then the fit)");
    emu_figure("m4f_calibration_store_bytes", sizeof calibration, "bytes (calibration_t)");
    emu_figure("m4f_calibration_samples_used", result.samples_used, "samples");
    emu_figure("m4f_calibration_good", calibration_good(&result) ? 1 : 0, "(1 good, 0 poor)");
    /* The fitted lengths to the micrometre, to set beside the host's. */
    emu_figure("m4f_calibration_upper_arm_um", (int64_t)(result.value.upper_arm_m * 1e6f + 0.5f),
               "um");
    emu_figure("m4f_calibration_forearm_um", (int64_t)(result.value.forearm_m * 1e6f + 0.5f), "um");
    return 0;
}
