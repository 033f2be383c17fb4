/* The profiling image of armpose-emu (emu_replay.h): the firmware built with the estimator's
 * stage hook (emu_profile.h), so --bench prints the step's cost stage by stage, and the
 * sensor front end's cost when the session has the adc_* columns, in place of the step
 * figures. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "emu_figure.h"
#include "emu_frontend_bench.h"
#include "emu_replay.h"
#include "emu_stat.h"
#include "emu_step_profile.h"
#include "emu_step_replay.h"
#include "semihosting.h"

emu_profile_t emu_profile;

typedef struct {
    emu_stat_t stage[ESTIMATOR_STAGE_COUNT];
    emu_stat_t other;
    emu_stat_t profiled_step;
    emu_stat_t frontend;
    uint32_t residual; /* hook instructions charged per call */
    bool frontend_ok;
} profile_stats_t;

static profile_stats_t stats;

/* Instructions the hook leaves in the charged stretch per call: two hooks in a row. */
__attribute__((noinline)) static uint32_t profile_residual(void)
{
    memset(&emu_profile, 0, sizeof emu_profile);
    emu_profile.mark = emu_profile.last_entry = emu_counter_read();
    emu_profile_stage(ESTIMATOR_STAGE_INPUT);
    emu_profile_stage(ESTIMATOR_STAGE_POSTURE);
    return emu_profile.charged[ESTIMATOR_STAGE_POSTURE];
}

void emu_step_profile_start(void)
{
    stats.residual = profile_residual();
    stats.frontend_ok = emu_frontend_init();
}

void emu_step_profile_measured(uint32_t whole)
{
    uint32_t calls = 0;
    uint32_t staged = 0;
    unsigned i;
    emu_profile.excluded += emu_profile.mark - emu_profile.last_entry;
    for (i = 0; i < ESTIMATOR_STAGE_COUNT; i++) {
        uint32_t overhead = stats.residual * emu_profile.calls[i];
        uint32_t charged = emu_profile.charged[i];
        uint32_t net = charged > overhead ? charged - overhead : 0u;
        emu_stat_add(&stats.stage[i], net);
        staged += net;
        calls += emu_profile.calls[i];
    }
    uint32_t hooks = emu_profile.excluded + stats.residual * calls;
    uint32_t net_whole = whole > hooks ? whole - hooks : 0u;
    emu_stat_add(&stats.profiled_step, net_whole);
    emu_stat_add(&stats.other, net_whole > staged ? net_whole - staged : 0u);
}

bool emu_step_profile_row(const session_stream_t *session, const session_values_t *row)
{
    uint32_t cost;
    if (!stats.frontend_ok || !session_stream_has(session, SESSION_SLOT_ADC_FIRST)) {
        return true;
    }
    if (!emu_frontend_step(&row->value[SESSION_SLOT_ADC_FIRST], &cost)) {
        emu_replay_error(session->name, ": an adc_* value is not a count", NULL);
        return false;
    }
    emu_stat_add(&stats.frontend, cost);
    return true;
}

static void print_profile(void)
{
    static const char *const names[ESTIMATOR_STAGE_COUNT] = {
        [ESTIMATOR_STAGE_INPUT] = "input",       [ESTIMATOR_STAGE_PREDICT] = "ekf_predict",
        [ESTIMATOR_STAGE_UPDATE] = "ekf_update", [ESTIMATOR_STAGE_GAUSS_NEWTON] = "gauss_newton",
        [ESTIMATOR_STAGE_POSTURE] = "posture",
    };
    const size_t prefix = sizeof EMU_FIGURE_PREFIX - 1;
    char name[64];
    unsigned i;
    for (i = 0; i < ESTIMATOR_STAGE_COUNT; i++) {
        size_t n = strlen(names[i]);
        memcpy(name, EMU_FIGURE_PREFIX, prefix);
        memcpy(name + prefix, names[i], n);
        memcpy(name + prefix + n, "_instructions_mean", sizeof "_instructions_mean");
        emu_figure(name, (int64_t)emu_stat_mean(&stats.stage[i]), "instructions");
        memcpy(name + prefix + n, "_instructions_max", sizeof "_instructions_max");
        emu_figure(name, stats.stage[i].max, "instructions");
    }
    emu_figure(EMU_FIGURE_PREFIX "other_instructions_mean", (int64_t)emu_stat_mean(&stats.other),
               "instructions (call, flags, publish: the rest of the step)");
    emu_figure(EMU_FIGURE_PREFIX "profiled_step_instructions_mean",
               (int64_t)emu_stat_mean(&stats.profiled_step),
               "instructions (sum of the stages; hook bookkeeping taken out)");
    emu_figure(EMU_FIGURE_PREFIX "profile_hook_residual", stats.residual,
               "instructions per hook call (subtracted)");
    if (stats.frontend.count > 0) {
        emu_figure(EMU_FIGURE_PREFIX "frontend_instructions_mean",
                   (int64_t)emu_stat_mean(&stats.frontend),
                   "instructions (sensor_frontend_convert, adc_* columns)");
        emu_figure(EMU_FIGURE_PREFIX "frontend_instructions_max", stats.frontend.max,
                   "instructions");
    } else {
        sh_puts_stdout(EMU_FIGURE_PREFIX "frontend_instructions_mean: n/a (no adc_* columns or "
                                         "the front end did not initialise)\n");
    }
}

int main(void)
{
    /* The front end's cost needs the adc_* sums beside the SI columns. */
    static const emu_replay_image_t image = {
        .si_mode = SESSION_MODE_SI_PLUS_ADC,
        .replay_si = emu_step_replay,
        .print_si_bench = print_profile,
    };
    return emu_replay_main(&image);
}
