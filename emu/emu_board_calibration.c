/* The board's calibration end to end on the emulated Cortex-M4F (make test-target):
 *
 *   armpose-emu-board-calibration.elf --input SESSION.csv --seconds S --start-row N
 * (whole seconds; N the 0-based row before which the calibration starts)
 *
 * The board application's own code, on the target:
 *   1. boot: settings_store_load from a flash of two slots (RAM here: QEMU models no flash
 *      writes) that starts erased, so the defaults;
 *   2. the session's ADC rows through the application (app_replay), with a calibration
 *      started at the first row (app_calibration_start for S seconds) and fed every sample
 *      the estimator gets, as app_loop.c does;
 *   3. the fit (app_calibration_solve, its tick counted), accept, settings_store_save;
 *   4. a restart: settings_store_load again from the same flash.
 * Prints `emu_*: value unit` lines: the states passed, the verdict, where the settings came
 * from after the restart and the geometry they hold (micrometres, quaternion components in
 * millionths, signed).
 *
 * Exit status: 0; 1 a data error or a step that failed; 2 usage. */
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "app_calibration.h"
#include "app_replay.h"
#include "emu_figure.h"
#include "hal_storage.h"
#include "semihosting.h"
#include "session_sample.h"
#include "settings_store.h"

#define PATH_MAX_LENGTH 512u
/* A record is a few hundred bytes: a small slot keeps the RAM flash beside the store. */
#define SLOT_BYTES 1024u

static calibration_t store;
static app_replay_t replay;
static session_stream_t session;
static uint8_t flash[HAL_STORAGE_SLOTS][SLOT_BYTES];
static uint32_t passes;

/* ---------------------------------------------------------------- the flash (hal_storage.h) */

uint32_t hal_storage_slot_size(void)
{
    return SLOT_BYTES;
}

static bool in_slot(uint32_t slot, uint32_t offset, uint32_t size)
{
    return slot < HAL_STORAGE_SLOTS && offset <= SLOT_BYTES && size <= SLOT_BYTES - offset;
}

hal_status_t hal_storage_read(uint32_t slot, uint32_t offset, void *data, uint32_t size)
{
    if (!in_slot(slot, offset, size)) {
        return HAL_ERROR_ARGUMENT;
    }
    memcpy(data, &flash[slot][offset], size);
    return HAL_OK;
}

hal_status_t hal_storage_erase(uint32_t slot)
{
    if (slot >= HAL_STORAGE_SLOTS) {
        return HAL_ERROR_ARGUMENT;
    }
    memset(flash[slot], 0xFF, SLOT_BYTES);
    return HAL_OK;
}

/* Flash programming only clears bits: a write over unerased bytes is what it would be. */
hal_status_t hal_storage_write(uint32_t slot, uint32_t offset, const void *data, uint32_t size)
{
    const uint8_t *bytes = data;
    uint32_t i;
    if (!in_slot(slot, offset, size)) {
        return HAL_ERROR_ARGUMENT;
    }
    for (i = 0; i < size; i++) {
        flash[slot][offset + i] &= bytes[i];
    }
    return HAL_OK;
}

/* ---------------------------------------------------------------- output */

static int64_t scaled(float value, float scale)
{
    float v = value * scale;
    return (int64_t)(v < 0.0f ? v - 0.5f : v + 0.5f);
}

static void fail(const char *what)
{
    sh_puts_stderr(what);
    sh_puts_stderr("\n");
}

/* ---------------------------------------------------------------- the run */

static void count_pass(void *context)
{
    (void)context;
    passes++;
}

static uint32_t whole_number(const char *text)
{
    uint32_t whole = 0;
    while (*text >= '0' && *text <= '9' && whole < 100000000u) {
        whole = whole * 10u + (uint32_t)(*text++ - '0');
    }
    return whole;
}

/* "--input PATH --seconds S --start-row N" from the semihosting command line. Whole
 * numbers: strtof would pull newlib's reentrant stdio into the image. */
static bool parse(char *path, float *seconds, uint32_t *start_row)
{
    static char cmdline[PATH_MAX_LENGTH + 64u];
    const char *p, *s;
    size_t length;
    if (!sh_get_cmdline(cmdline, sizeof cmdline)) {
        return false;
    }
    p = strstr(cmdline, "--input ");
    s = strstr(cmdline, "--seconds ");
    {
        const char *r = strstr(cmdline, "--start-row ");
        *start_row = r != NULL ? whole_number(r + strlen("--start-row ")) : 0u;
    }
    if (p == NULL || s == NULL) {
        return false;
    }
    p += strlen("--input ");
    length = strcspn(p, " ");
    if (length == 0u || length >= PATH_MAX_LENGTH) {
        return false;
    }
    memcpy(path, p, length);
    path[length] = '\0';
    *seconds = (float)whole_number(s + strlen("--seconds "));
    return *seconds > 0.0f;
}

static void print_geometry(const app_settings_t *c)
{
    emu_figure("emu_settings_upper_arm", scaled(c->upper_arm_m, 1e6f), "um");
    emu_figure("emu_settings_forearm", scaled(c->forearm_m, 1e6f), "um");
    emu_figure("emu_settings_shoulder_x", scaled(c->shoulder_m.x, 1e6f), "um");
    emu_figure("emu_settings_shoulder_y", scaled(c->shoulder_m.y, 1e6f), "um");
    emu_figure("emu_settings_shoulder_z", scaled(c->shoulder_m.z, 1e6f), "um");
    emu_figure("emu_settings_mount_q0", scaled(c->mount.w, 1e6f), "millionths");
    emu_figure("emu_settings_mount_q1", scaled(c->mount.x, 1e6f), "millionths");
    emu_figure("emu_settings_mount_q2", scaled(c->mount.y, 1e6f), "millionths");
    emu_figure("emu_settings_mount_q3", scaled(c->mount.z, 1e6f), "millionths");
    emu_figure("emu_settings_accel_a_z", scaled(c->accel_a_m.z, 1e6f), "um");
    emu_figure("emu_settings_accel_b_z", scaled(c->accel_b_m.z, 1e6f), "um");
}

int main(void)
{
    char path[PATH_MAX_LENGTH];
    float seconds;
    uint32_t start_row, row_index = 0;
    app_settings_t settings, restarted;
    settings_store_t flash_store;
    app_calibration_t calibration;
    session_values_t row;
    session_status_t status;
    int32_t input;
    uint32_t collected_rows = 0;

    if (!parse(path, &seconds, &start_row)) {
        fail("usage: --input SESSION.csv --seconds S [--start-row N]");
        return 2;
    }
    (void)hal_storage_erase(0);
    (void)hal_storage_erase(1);
    emu_figure("emu_boot_source", (int64_t)settings_store_load(&flash_store, &settings),
               "(0 flash, 1 defaults: empty, 2 defaults: invalid)");
    if (app_replay_init(&replay, &settings) != APP_OK) {
        fail("the application refused its settings");
        return 1;
    }
    app_calibration_init(&calibration, &store);
    input = sh_open(path, SH_MODE_READ_BINARY);
    if (input < 0 || emu_open_session(&session, &input, path, SESSION_MODE_ADC) != SESSION_OK) {
        fail(input < 0 ? "cannot open the session" : session_stream_error(&session)->message);
        return 1;
    }
    while ((status = session_stream_next(&session, &row)) == SESSION_OK) {
        app_step_result_t result;
        if (row_index++ == start_row &&
            app_calibration_start(&calibration, &settings, seconds) != APP_CALIBRATION_OK) {
            fail("the calibration did not start");
            return 1;
        }
        app_replay_row(&replay, row.time_us, row.adc, session_wrist(&row), session_hand(&row),
                       &result);
        if (result.estimated && calibration.state == APP_CALIBRATION_COLLECTING) {
            app_calibration_add(&calibration, &result.sample);
            collected_rows++;
        }
    }
    (void)sh_close(input);
    if (status != SESSION_END) {
        fail(session_stream_error(&session)->message);
        return 1;
    }
    emu_figure("emu_rows_collected", collected_rows, "rows");
    emu_figure("emu_state_after_rows", calibration.state, "(1 collecting, 2 solving)");
    if (calibration.state == APP_CALIBRATION_COLLECTING &&
        app_calibration_finish(&calibration) != APP_CALIBRATION_OK) {
        fail("the collection did not finish");
        return 1;
    }
    app_calibration_solve(&calibration, count_pass, NULL);
    emu_figure("emu_solve_passes", passes, "passes");
    emu_figure("emu_state_after_solve", calibration.state, "(3 result)");
    emu_figure("emu_calibration_good", app_calibration_result_good(&calibration) ? 1 : 0,
               "(1 good)");
    emu_figure("emu_calibration_samples_used", calibration.result.samples_used, "samples");
    if (app_calibration_accept(&calibration, &settings) != APP_CALIBRATION_OK) {
        fail("the result was not accepted");
        return 1;
    }
    emu_figure("emu_save", (int64_t)settings_store_save(&flash_store, &settings), "(0 ok)");
    (void)app_calibration_reject(&calibration);

    /* The restart: nothing but the flash carries over. */
    memset(&restarted, 0, sizeof restarted);
    emu_figure("emu_restart_source", (int64_t)settings_store_load(&flash_store, &restarted),
               "(0 flash)");
    print_geometry(&restarted);
    return 0;
}
