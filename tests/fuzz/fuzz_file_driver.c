/* A stand-in for libFuzzer's main, so that a target built with gcc (no clang needed) replays
 * a corpus or a crash under the host sanitizers: each argument is a file, or a directory
 * whose regular files are taken in name order (a fixed order keeps runs comparable).
 *
 * Every input goes to LLVMFuzzerTestOneInput once. A target reports a broken invariant by
 * aborting and the sanitizers by exiting non-zero, so reaching the end means every input
 * passed. Exit 2 for an input that cannot be read: a replay that read nothing passed
 * nothing. */
#define _POSIX_C_SOURCE 200809L

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fuzz_target.h"

/* An input larger than this is no input of these targets' (both read a few kB at most). */
#define MAX_INPUT_BYTES (1u << 20)

static int run_file(const char *path)
{
    FILE *file = fopen(path, "rb");
    if (file == NULL) {
        perror(path);
        return -1;
    }
    uint8_t *buffer = malloc(MAX_INPUT_BYTES + 1u);
    if (buffer == NULL) {
        fclose(file);
        fprintf(stderr, "%s: out of memory\n", path);
        return -1;
    }
    size_t size = fread(buffer, 1, MAX_INPUT_BYTES + 1u, file);
    int failed = ferror(file) || size > MAX_INPUT_BYTES;
    fclose(file);
    if (failed) {
        free(buffer);
        fprintf(stderr, "%s: read error or larger than %u bytes\n", path, MAX_INPUT_BYTES);
        return -1;
    }
    /* A copy of exactly `size` bytes: ASan then catches a read past the input's end. */
    uint8_t *input = malloc(size > 0u ? size : 1u);
    if (input == NULL) {
        free(buffer);
        fprintf(stderr, "%s: out of memory\n", path);
        return -1;
    }
    memcpy(input, buffer, size);
    free(buffer);
    (void)LLVMFuzzerTestOneInput(input, size);
    free(input);
    return 0;
}

static int by_name(const struct dirent **a, const struct dirent **b)
{
    return strcmp((*a)->d_name, (*b)->d_name);
}

/* Files run, or -1 when something could not be read. */
static long run_path(const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0) {
        perror(path);
        return -1;
    }
    if (!S_ISDIR(st.st_mode)) {
        return run_file(path) == 0 ? 1 : -1;
    }
    struct dirent **entries = NULL;
    int n = scandir(path, &entries, NULL, by_name);
    if (n < 0) {
        perror(path);
        return -1;
    }
    long ran = 0;
    for (int i = 0; i < n; i++) {
        if (ran >= 0) {
            size_t length = strlen(path) + strlen(entries[i]->d_name) + 2u;
            char *child = malloc(length);
            if (child == NULL) {
                ran = -1;
            } else {
                snprintf(child, length, "%s/%s", path, entries[i]->d_name);
                struct stat cst;
                if (stat(child, &cst) == 0 && S_ISREG(cst.st_mode)) {
                    ran = run_file(child) == 0 ? ran + 1 : -1;
                }
                free(child);
            }
        }
        free(entries[i]);
    }
    free(entries);
    return ran;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: %s FILE_OR_DIRECTORY...\n", argv[0]);
        return 2;
    }
    long total = 0;
    for (int i = 1; i < argc; i++) {
        long ran = run_path(argv[i]);
        if (ran < 0) {
            return 2;
        }
        total += ran;
    }
    printf("%ld inputs passed\n", total);
    return total > 0 ? 0 : 2;
}
