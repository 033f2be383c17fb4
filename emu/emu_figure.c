/* Benchmark and harness figures, and the session reader, over semihosting (emu_figure.h). */
#include "emu_figure.h"

#include "semihosting.h"

void emu_figure(const char *name, int64_t value, const char *unit)
{
    char text[24];
    unsigned n = 0;
    uint64_t magnitude = value < 0 ? 0u - (uint64_t)value : (uint64_t)value;
    do {
        text[sizeof text - 2u - n++] = (char)('0' + magnitude % 10u);
        magnitude /= 10u;
    } while (magnitude != 0u);
    if (value < 0) {
        text[sizeof text - 2u - n++] = '-';
    }
    text[sizeof text - 1u] = '\0';
    sh_puts_stdout(name);
    sh_puts_stdout(": ");
    sh_puts_stdout(&text[sizeof text - 1u - n]);
    sh_puts_stdout(" ");
    sh_puts_stdout(unit);
    sh_puts_stdout("\n");
}

static int32_t read_semihosting(session_source_t *source, char *buffer, uint32_t size)
{
    return sh_read(*(const int32_t *)source->context, buffer, size);
}

session_status_t emu_open_session(session_stream_t *session, int32_t *handle, const char *path,
                                  session_mode_t mode)
{
    static char buffer[EMU_SESSION_BUFFER];
    static session_source_t source;
    const session_stream_config_t config = {buffer, sizeof buffer, NULL};
    source = (session_source_t){read_semihosting, handle, false, NULL};
    return session_stream_open(session, &source, &config, path, mode);
}
