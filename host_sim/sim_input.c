#define _POSIX_C_SOURCE 200809L
#include "sim_input.h"

#include <sys/stat.h>

bool sim_input_is_stream(FILE *file)
{
    struct stat st;
    int fd = fileno(file);
    if (fd < 0 || fstat(fd, &st) != 0) {
        return false;
    }
    return !S_ISREG(st.st_mode);
}
