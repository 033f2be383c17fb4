/* hal_storage.h on the host: the board's two configuration sectors as two files (or RAM),
 * with flash semantics, so that a configuration saved in one run is what the next run
 * loads, and a writer that relies on overwriting programmed bytes fails here as it would on
 * the board. Erase fills 0xff, a write ANDs into what is there, and both are written
 * through and fsync'ed before they return: a run killed after a save keeps it. */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "hal_storage.h"
#include "host_hal.h"
#include "sim_text.h"

static struct {
    bool files;
    int fd[HAL_STORAGE_SLOTS];
    char path[HAL_STORAGE_SLOTS][4096];
    uint8_t ram[HAL_STORAGE_SLOTS][HOST_STORAGE_SLOT_SIZE];
    bool reported;
} st = {.fd = {-1, -1}};

static void report(uint32_t slot, const char *what)
{
    if (!st.reported) {
        st.reported = true;
        char shown[SIM_TEXT_PATH];
        int saved = errno;
        fprintf(stderr, "armpose-sim: storage %s: %s: %s\n",
                sim_text_escape_string(shown, sizeof shown, st.path[slot]), what, strerror(saved));
    }
}

static bool whole(int fd, void *data, size_t size, off_t offset, bool write_it)
{
    uint8_t *p = data;
    while (size > 0) {
        ssize_t n = write_it ? pwrite(fd, p, size, offset) : pread(fd, p, size, offset);
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            if (n == 0) {
                errno = EIO;
            }
            return false;
        }
        p += n;
        size -= (size_t)n;
        offset += n;
    }
    return true;
}

static bool fill_erased(int fd)
{
    uint8_t erased[HOST_STORAGE_SLOT_SIZE];
    memset(erased, 0xff, sizeof erased);
    return whole(fd, erased, sizeof erased, 0, true) && fsync(fd) == 0;
}

bool host_storage_open(const char *directory, char error[HOST_ERROR_MAX])
{
    char shown[SIM_TEXT_PATH];
    host_storage_close();
    memset(st.ram, 0xff, sizeof st.ram);
    st.files = directory != NULL;
    st.reported = false;
    if (!st.files) {
        return true;
    }
    if (mkdir(directory, 0777) != 0 && errno != EEXIST) {
        int saved = errno;
        (void)snprintf(error, HOST_ERROR_MAX, "--storage %s: %s",
                       sim_text_escape_string(shown, sizeof shown, directory), strerror(saved));
        return false;
    }
    for (uint32_t slot = 0; slot < HAL_STORAGE_SLOTS; slot++) {
        int n = snprintf(st.path[slot], sizeof st.path[slot], "%s/slot%u.bin", directory,
                         (unsigned)slot);
        if (n < 0 || (size_t)n >= sizeof st.path[slot]) {
            (void)snprintf(error, HOST_ERROR_MAX, "--storage %s: path too long",
                           sim_text_escape_string(shown, sizeof shown, directory));
            return false;
        }
        int fd = open(st.path[slot], O_RDWR | O_CREAT, 0666);
        struct stat info;
        if (fd < 0 || fstat(fd, &info) != 0) {
            int saved = errno;
            (void)snprintf(error, HOST_ERROR_MAX, "%s: %s",
                           sim_text_escape_string(shown, sizeof shown, st.path[slot]),
                           strerror(saved));
            if (fd >= 0) {
                (void)close(fd);
            }
            host_storage_close();
            return false;
        }
        st.fd[slot] = fd;
        if (info.st_size == 0) {
            if (!fill_erased(fd)) {
                int saved = errno;
                (void)snprintf(error, HOST_ERROR_MAX, "%s: %s",
                               sim_text_escape_string(shown, sizeof shown, st.path[slot]),
                               strerror(saved));
                host_storage_close();
                return false;
            }
        } else if (info.st_size != (off_t)HOST_STORAGE_SLOT_SIZE) {
            (void)snprintf(error, HOST_ERROR_MAX,
                           "%s: %lld bytes, a storage slot has %u: not "
                           "a slot file of armpose-sim",
                           sim_text_escape_string(shown, sizeof shown, st.path[slot]),
                           (long long)info.st_size, HOST_STORAGE_SLOT_SIZE);
            host_storage_close();
            return false;
        }
    }
    return true;
}

int host_storage_fd(uint32_t slot)
{
    return st.files && slot < HAL_STORAGE_SLOTS ? st.fd[slot] : -1;
}

void host_storage_close(void)
{
    for (uint32_t slot = 0; slot < HAL_STORAGE_SLOTS; slot++) {
        if (st.fd[slot] >= 0) {
            (void)close(st.fd[slot]);
            st.fd[slot] = -1;
        }
    }
}

static bool in_slot(uint32_t slot, uint32_t offset, uint32_t size)
{
    return slot < HAL_STORAGE_SLOTS && offset <= HOST_STORAGE_SLOT_SIZE &&
           size <= HOST_STORAGE_SLOT_SIZE - offset;
}

uint32_t hal_storage_slot_size(void)
{
    return HOST_STORAGE_SLOT_SIZE;
}

hal_status_t hal_storage_read(uint32_t slot, uint32_t offset, void *data, uint32_t size)
{
    if (!in_slot(slot, offset, size) || (data == NULL && size > 0u)) {
        return HAL_ERROR_ARGUMENT;
    }
    if (!st.files) {
        memcpy(data, &st.ram[slot][offset], size);
        return HAL_OK;
    }
    if (!whole(st.fd[slot], data, size, (off_t)offset, false)) {
        report(slot, "read");
        return HAL_ERROR_HARDWARE;
    }
    return HAL_OK;
}

hal_status_t hal_storage_erase(uint32_t slot)
{
    if (slot >= HAL_STORAGE_SLOTS) {
        return HAL_ERROR_ARGUMENT;
    }
    if (!st.files) {
        memset(st.ram[slot], 0xff, HOST_STORAGE_SLOT_SIZE);
        return HAL_OK;
    }
    if (!fill_erased(st.fd[slot])) {
        report(slot, "erase");
        return HAL_ERROR_HARDWARE;
    }
    return HAL_OK;
}

hal_status_t hal_storage_write(uint32_t slot, uint32_t offset, const void *data, uint32_t size)
{
    if (!in_slot(slot, offset, size) || (data == NULL && size > 0u)) {
        return HAL_ERROR_ARGUMENT;
    }
    uint8_t cells[HOST_STORAGE_SLOT_SIZE];
    const uint8_t *source = data;
    if (!st.files) {
        for (uint32_t i = 0; i < size; i++) {
            st.ram[slot][offset + i] &= source[i];
        }
        return memcmp(&st.ram[slot][offset], data, size) == 0 ? HAL_OK : HAL_ERROR_VERIFY;
    }
    int fd = st.fd[slot];
    if (!whole(fd, cells, size, (off_t)offset, false)) {
        report(slot, "read");
        return HAL_ERROR_HARDWARE;
    }
    for (uint32_t i = 0; i < size; i++) {
        cells[i] &= source[i];
    }
    if (!whole(fd, cells, size, (off_t)offset, true) || fsync(fd) != 0) {
        report(slot, "write");
        return HAL_ERROR_HARDWARE;
    }
    /* Read back, as the board's driver verifies its programming. */
    if (!whole(fd, cells, size, (off_t)offset, false)) {
        report(slot, "read");
        return HAL_ERROR_HARDWARE;
    }
    return memcmp(cells, data, size) == 0 ? HAL_OK : HAL_ERROR_VERIFY;
}
