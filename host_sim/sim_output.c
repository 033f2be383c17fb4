/* The outputs of armpose-sim: see sim_output.h. */
/* realpath is XSI. */
#define _XOPEN_SOURCE 700

#include "sim_output.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sim_text.h"

#define PROGRAM "armpose-sim"

/* Temporary output: a path the signal handler can unlink, so an interrupted run leaves no
 * stray file next to the output. Written before the handler is armed, read only by it. */

static char temp_path[4096];
static volatile sig_atomic_t temp_exists = 0;

static void on_fatal_signal(int sig)
{
    if (temp_exists) {
        (void)unlink(temp_path); /* async-signal-safe */
    }
    (void)signal(sig, SIG_DFL);
    (void)raise(sig);
}

void sim_catch_signals(const int *signals, size_t count, void (*handler)(int))
{
    struct sigaction action;
    size_t i;

    memset(&action, 0, sizeof action);
    action.sa_handler = handler;
    (void)sigemptyset(&action.sa_mask);
    for (i = 0; i < count; i++) {
        (void)sigaction(signals[i], &action, NULL);
    }
}

static void arm_signal_handlers(void)
{
    static const int signals[] = {SIGINT, SIGTERM, SIGHUP, SIGPIPE};
    sim_catch_signals(signals, sizeof signals / sizeof signals[0], on_fatal_signal);
}

static void remove_temp(void)
{
    if (temp_exists) {
        temp_exists = 0;
        (void)unlink(temp_path);
    }
}

/* Opens the temporary output beside `path`: same directory, so the final rename is atomic
 * and cannot cross file systems. */
static FILE *open_temp_output(const char *path)
{
    int fd;
    mode_t mask;
    FILE *file;
    int n = snprintf(temp_path, sizeof temp_path, "%s.tmp.XXXXXX", path);

    if (n < 0 || (size_t)n >= sizeof temp_path) {
        errno = ENAMETOOLONG;
        return NULL;
    }
    fd = mkstemp(temp_path);
    if (fd < 0) {
        return NULL;
    }
    temp_exists = 1;
    /* mkstemp creates the file 0600; the output should get the permissions any other
     * newly created file would. */
    mask = umask(0);
    (void)umask(mask);
    (void)fchmod(fd, (mode_t)(0666 & ~mask));
    file = fdopen(fd, "wb");
    if (file == NULL) {
        int saved = errno;
        (void)close(fd);
        remove_temp();
        errno = saved;
    }
    return file;
}

const char *sim_output_name(const sim_output_t *out)
{
    return out->kind == SIM_OUTPUT_STDOUT ? "<stdout>" : sim_text_path(out->path);
}

/* How to write the path: SIM_OUTPUT_REPLACE (with *target set for a link to a regular file) or
 * SIM_OUTPUT_DIRECT; false with errno set for a path that cannot be an output. */
static bool output_kind_of(const char *path, sim_output_kind_t *kind, char **target)
{
    struct stat link;
    struct stat info;
    *target = NULL;
    *kind = SIM_OUTPUT_REPLACE;
    /* Absent, a regular file, or a link to nothing: a new regular file takes its place. */
    if (lstat(path, &link) != 0 || S_ISREG(link.st_mode) || stat(path, &info) != 0) {
        return true;
    }
    if (S_ISDIR(info.st_mode)) {
        errno = EISDIR;
        return false;
    }
    if (S_ISREG(info.st_mode)) {
        *target = realpath(path, NULL);
        if (*target != NULL) {
            return true;
        }
    }
    *kind = SIM_OUTPUT_DIRECT;
    return true;
}

/* The path opened for writing as it is. No O_CREAT: a path that vanished since it was
 * looked at is not recreated here. A regular file reached this way (a link that could not
 * be resolved) is truncated, as the shell's > would. */
static FILE *open_direct(const char *path)
{
    struct stat info;
    FILE *file;
    int fd = open(path, O_WRONLY | O_NOCTTY);
    if (fd < 0) {
        return NULL;
    }
    if (fstat(fd, &info) != 0 || (S_ISREG(info.st_mode) && ftruncate(fd, 0) != 0) ||
        (file = fdopen(fd, "wb")) == NULL) {
        int saved = errno;
        (void)close(fd);
        errno = saved;
        return NULL;
    }
    return file;
}

bool sim_output_open(sim_output_t *out, const char *path)
{
    out->path = path;
    out->target = NULL;
    out->file = NULL;
    if (strcmp(path, "-") == 0) {
        out->kind = SIM_OUTPUT_STDOUT;
        out->file = stdout;
        return true;
    }
    if (!output_kind_of(path, &out->kind, &out->target)) {
        fprintf(stderr, PROGRAM ": %s: %s\n", sim_text_path(path), strerror(errno));
        return false;
    }
    if (out->kind == SIM_OUTPUT_DIRECT) {
        out->file = open_direct(path);
        if (out->file == NULL) {
            fprintf(stderr, PROGRAM ": %s: %s\n", sim_text_path(path), strerror(errno));
            return false;
        }
        return true;
    }
    arm_signal_handlers();
    out->file = open_temp_output(out->target != NULL ? out->target : path);
    if (out->file == NULL) {
        fprintf(stderr, PROGRAM ": cannot create a temporary file beside %s: %s\n",
                sim_text_path(out->target != NULL ? out->target : path), strerror(errno));
        free(out->target);
        out->target = NULL;
        return false;
    }
    return true;
}

bool sim_output_close(sim_output_t *out, bool ok, int write_errno)
{
    bool failed;
    int error_number = write_errno;
    if (out->file == NULL) {
        return ok;
    }
    if (out->kind == SIM_OUTPUT_STDOUT) {
        errno = 0;
        failed = fflush(stdout) != 0;
        failed = ferror(stdout) != 0 || failed;
    } else {
        failed = ferror(out->file) != 0;
        errno = 0;
        /* fclose reports what the last fflush could not: delayed write errors, disk full
         * on network file systems. Only then is the output complete. */
        if (fclose(out->file) != 0) {
            failed = true;
        }
    }
    out->file = NULL;
    if (error_number == 0) {
        error_number = errno != 0 ? errno : EIO;
    }
    if (failed && ok) {
        fprintf(stderr, PROGRAM ": %s: write error: %s\n", sim_output_name(out),
                strerror(error_number));
        ok = false;
    }
    if (out->kind == SIM_OUTPUT_REPLACE) {
        const char *final = out->target != NULL ? out->target : out->path;
        if (ok) {
            if (rename(temp_path, final) != 0) {
                fprintf(stderr, PROGRAM ": cannot rename %s to %s: %s\n", sim_text_path(temp_path),
                        sim_text_path(final), strerror(errno));
                ok = false;
            } else {
                temp_exists = 0;
            }
        }
        if (!ok) {
            remove_temp();
        }
        free(out->target);
        out->target = NULL;
    }
    return ok;
}

bool sim_output_is_input(const char *path, int fd)
{
    struct stat output;
    struct stat input;
    bool exists =
        strcmp(path, "-") == 0 ? fstat(STDOUT_FILENO, &output) == 0 : stat(path, &output) == 0;
    return exists && fd >= 0 && fstat(fd, &input) == 0 && output.st_dev == input.st_dev &&
           output.st_ino == input.st_ino && !S_ISCHR(output.st_mode) && !S_ISSOCK(output.st_mode);
}
