/* The simulated board's main: firmware/app/app_loop.h over the host HAL. app_loop_run never
 * returns, so the same rule (poll; idle only when nothing was processed and nothing is
 * queued) is spelt out here with an end: the session's last row. */
#include <stdio.h>
#include <string.h>

#include "app_replay.h"
#include "armpose/calibration.h"
#include "hal_board.h"
#include "host_hal.h"
#include "sim_config.h"
#include "sim_text.h"

/* After the last row, how long a live bus may keep the transmit queue from draining. */
#define DRAIN_TIMEOUT_US 1000000u

static app_loop_t loop; /* large: not on the stack */
static calibration_t calibration_store;
static app_replay_t view; /* for app_replay.h's summary text */

static const char *boot_name(app_loop_boot_t boot)
{
    switch (boot) {
        case APP_LOOP_BOOT_OK:
            return "ok";
        case APP_LOOP_BOOT_CLOCK:
            return "clock";
        case APP_LOOP_BOOT_SETTINGS:
            return "settings";
        case APP_LOOP_BOOT_CAN:
            return "can";
        case APP_LOOP_BOOT_WATCHDOG:
            return "watchdog";
        case APP_LOOP_BOOT_SAMPLING:
            return "sampling";
    }
    return "unknown";
}

static const char *source_name(settings_source_t source)
{
    switch (source) {
        case SETTINGS_SOURCE_FLASH:
            return "flash";
        case SETTINGS_SOURCE_DEFAULTS_EMPTY:
            return "defaults";
        case SETTINGS_SOURCE_DEFAULTS_INVALID:
            return "defaults-invalid";
    }
    return "unknown";
}

/* The command line's geometry over the booted settings. 0, or 2 with the message printed. */
static int apply_geometry(const host_geometry_t *g)
{
    app_settings_t settings = loop.app.settings;
    if (g->upper_arm_given) {
        settings.upper_arm_m = g->upper_arm_m;
    }
    if (g->forearm_given) {
        settings.forearm_m = g->forearm_m;
    }
    if (g->accel_a_given) {
        settings.accel_a_m = g->accel_a_m;
    }
    if (g->accel_b_given) {
        settings.accel_b_m = g->accel_b_m;
    }
    if (g->shoulder_given) {
        settings.shoulder_m = g->shoulder_m;
    }
    if (g->mount_given) {
        settings.mount = g->mount;
    }
    if (g->handle_offset_given) {
        settings.handle_offset = g->handle_offset;
    }
    if (memcmp(&settings, &loop.app.settings, sizeof settings) == 0) {
        return 0;
    }
    /* This build's rules on the estimator's configuration first, as armpose_sim.c checks
     * the ADC mode's: in the command line's words, and with the fixed-point limits. */
    estimator_config_t config;
    char fault[SIM_CONFIG_FAULT_MAX];
    app_settings_apply(&settings, &config, NULL);
    if (sim_config_fault(&config, &g->options, fault) != NULL) {
        fprintf(stderr, "armpose-sim: invalid configuration: %s\n", fault);
        return 2;
    }
    app_settings_error_t error = app_settings_validate(&settings);
    if (error != APP_SETTINGS_OK) {
        fprintf(stderr, "armpose-sim: invalid configuration: %s\n",
                app_settings_error_string(error));
        return 2;
    }
    /* Nothing has run yet: booting again with these settings is what the board would do
     * had it stored them, without a restart counted by app_reconfigure. */
    if (app_init(&loop.app, &settings) != APP_OK) {
        fprintf(stderr, "armpose-sim: invalid configuration: the application refused "
                        "settings that validate\n");
        return 2;
    }
    app_start(&loop.app);
    return 0;
}

static void print_summary(const host_app_config_t *config, uint32_t rows, uint32_t gyro_only,
                          double elapsed_s)
{
    char line[APP_REPLAY_SUMMARY_MAX];
    view.app = loop.app;
    view.rows = rows;
    view.gyro_only = gyro_only;
    (void)app_replay_summary_counts(&view, line);
    fprintf(stderr, "armpose-sim: %s (%.2f s, %.0f samples/s)\n", line, elapsed_s,
            elapsed_s > 0.0 ? (double)rows / elapsed_s : 0.0);
    (void)app_replay_summary_app(&view, line);
    fprintf(stderr, "armpose-sim: %s\n", line);

    const app_loop_counters_t *c = &loop.counters;
    fprintf(stderr,
            "armpose-sim: loop: boot=%s settings=%s tx_dropped=%u tx_clamped_values=%u "
            "config_requests=%u config_saves=%u storage_errors=%u tx_unsent=%u\n",
            boot_name(loop.boot), source_name(loop.settings_source), (unsigned)c->tx_dropped,
            (unsigned)c->tx_clamped_values, (unsigned)c->config_requests, (unsigned)c->config_saves,
            (unsigned)c->storage_errors, (unsigned)loop.tx_count);
    if (c->calibration_solves > 0u || loop.calibration.state != APP_CALIBRATION_IDLE) {
        fprintf(stderr,
                "armpose-sim: calibration: state=%u solves=%u accepts=%u collected_s=%.2f\n",
                (unsigned)loop.calibration.state, (unsigned)c->calibration_solves,
                (unsigned)c->calibration_accepts,
                (double)app_calibration_collected_s(&loop.calibration));
    }

    const host_can_counts_t *n = host_can_counts();
    const hal_can_status_t *bus = host_can_status();
    fprintf(stderr,
            "armpose-sim: can: received=%u filtered=%u error_frames=%u transmitted=%u "
            "tx_busy=%u tx_errors=%u rx_overruns=%u bus_off_events=%u error_passive=%d "
            "bus_off=%d rejects:",
            (unsigned)n->received, (unsigned)n->filtered, (unsigned)n->error_frames,
            (unsigned)n->transmitted, (unsigned)bus->tx_busy, (unsigned)n->tx_errors,
            (unsigned)bus->rx_overruns, (unsigned)bus->bus_off_events, bus->error_passive,
            bus->bus_off);
    for (int reason = CAN_REJECT_NONE + 1; reason < CAN_REJECT_COUNT; reason++) {
        fprintf(stderr, " %s=%u", can_reject_name((can_reject_t)reason),
                (unsigned)loop.can.rejects.count[reason]);
    }
    fputc('\n', stderr);

    host_pacing_counts_t pacing = host_sampling_counts();
    fprintf(stderr, "armpose-sim: board: pacing=%s released=%u", config->live ? "live" : "log",
            (unsigned)pacing.released);
    if (config->live) {
        fprintf(stderr, " on_pose=%u on_timeout=%u", (unsigned)pacing.on_pose,
                (unsigned)pacing.on_timeout);
    }
    fprintf(stderr, " watchdog_timeouts=%u fault_led=%s\n", (unsigned)host_watchdog_timeouts(),
            host_board_fault_led() ? "on" : "off");
}

static bool data_error(const host_app_config_t *config)
{
    const char *message;
    if (host_sampling_failed(&message) ||
        (config->log != NULL && host_can_log_failed(config->log, &message))) {
        fprintf(stderr, "armpose-sim: %s\n", message);
        return true;
    }
    return false;
}

int host_app_run(const host_app_config_t *config)
{
    uint64_t started = host_real_us();
    if (app_loop_boot(&loop) != APP_LOOP_BOOT_OK) {
        fprintf(stderr, "armpose-sim: boot: %s failed\n", boot_name(loop.boot));
        if (loop.boot == APP_LOOP_BOOT_SETTINGS) {
            return 2;
        }
    }
    app_loop_attach_calibration(&loop, &calibration_store);
    int status = apply_geometry(&config->geometry);
    if (status != 0) {
        return status;
    }
    host_sampling_watch_poses(&loop.app.counters.poses_received);
    if (config->live) {
        char shown[HOST_CAN_IFACE_TEXT_MAX];
        fprintf(stderr, "armpose-sim: ready on %s\n",
                sim_text_escape_string(shown, sizeof shown, config->interface));
    }

    uint32_t rows = 0;
    uint32_t gyro_only = 0;
    bool draining = false;
    uint64_t drain_deadline = 0;
    while (!*config->stop) {
        bool stepped = app_loop_poll(&loop);
        if (stepped) {
            rows++;
            if (loop.last.estimated && (loop.last.output.flags & ESTIMATOR_FLAG_GYRO_ONLY)) {
                gyro_only++;
            }
        }
        if (data_error(config)) {
            return 1;
        }
        if (host_sampling_finished()) {
            if (loop.tx_count == 0u) {
                break;
            }
            uint64_t now = host_real_us();
            if (!draining) {
                draining = true;
                drain_deadline = now + DRAIN_TIMEOUT_US;
            } else if (now > drain_deadline) {
                fprintf(stderr,
                        "armpose-sim: %u frames still queued after %.1f s: the bus "
                        "takes none\n",
                        (unsigned)loop.tx_count, DRAIN_TIMEOUT_US * 1e-6);
                break;
            }
        }
        if (!stepped && (loop.tx_count == 0u || host_can_tx_blocked())) {
            hal_board_idle();
        }
    }
    if (*config->stop) {
        fprintf(stderr, "armpose-sim: stopped by a signal after %u rows\n", (unsigned)rows);
    }
    if (!config->quiet) {
        print_summary(config, rows, gyro_only, (double)(host_real_us() - started) * 1e-6);
    }
    return 0;
}
