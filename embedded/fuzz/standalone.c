/*
 * main() for the fuzz target without libFuzzer (any C99 compiler, e.g. gcc with
 * -fsanitize=address,undefined in `make sanitize`):
 *
 *   fuzz_standalone --seeds DIR   write the seed corpus into DIR (seed-00, ...)
 *   fuzz_standalone FILE...       run the target on each file (a corpus, a crash
 *                                 file from libFuzzer); aborts on a violation,
 *                                 else prints how often each status was returned
 */
#include "fuzz_nhtrack.h"

#include "nhtrack.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_INPUT (1 << 20)

static int write_seeds(const char *dir)
{
    static uint8_t buf[4096];
    char path[4096];
    int k;
    size_t n;
    for (k = 0; (n = nhtrack_fuzz_seed(k, buf, sizeof buf)) > 0; ++k) {
        FILE *f;
        sprintf(path, "%.4000s/seed-%02d", dir, k);
        f = fopen(path, "wb");
        if (f == NULL || fwrite(buf, 1, n, f) != n || fclose(f) != 0) {
            fprintf(stderr, "fuzz_standalone: cannot write %s\n", path);
            return 1;
        }
    }
    printf("fuzz_standalone: wrote %d seeds to %s\n", k, dir);
    return 0;
}

int main(int argc, char **argv)
{
    static uint8_t buf[MAX_INPUT];
    const unsigned long *counts;
    int i, n_status;
    if (argc == 3 && strcmp(argv[1], "--seeds") == 0) {
        return write_seeds(argv[2]);
    }
    if (argc < 2) {
        fprintf(stderr, "usage: %s --seeds DIR | FILE...\n", argv[0]);
        return 2;
    }
    for (i = 1; i < argc; ++i) {
        FILE *f = fopen(argv[i], "rb");
        size_t n;
        if (f == NULL) {
            fprintf(stderr, "fuzz_standalone: cannot read %s\n", argv[i]);
            return 2;
        }
        n = fread(buf, 1, sizeof buf, f);
        fclose(f);
        LLVMFuzzerTestOneInput(buf, n);
    }
    printf("fuzz_standalone: %d inputs, no contract violation\n", argc - 1);
    counts = nhtrack_fuzz_status_counts(&n_status);
    for (i = 0; i < n_status; ++i) {
        printf("status %2d %-45s %lu calls\n", i, nhtrack_status_string((nhtrack_status)i),
               counts[i]);
    }
    return 0;
}
