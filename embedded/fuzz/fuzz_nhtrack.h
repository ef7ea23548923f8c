/*
 * Fuzz target of the nhtrack C API (fuzz_nhtrack.c). Linked either with libFuzzer
 * (clang -fsanitize=fuzzer, which supplies main) or with standalone.c (any C99
 * compiler: replays inputs and writes the seed corpus).
 */
#ifndef NHTRACK_FUZZ_H
#define NHTRACK_FUZZ_H

#include <stddef.h>
#include <stdint.h>

/** libFuzzer entry point: decodes one input, runs the API on it, abort()s on a
 *  contract violation (after printing what was violated). Always returns 0. */
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/** Writes seed input k into buf (at most cap bytes); returns its length, or 0 when
 *  there is no seed k (k = 0, 1, ... until 0). */
size_t nhtrack_fuzz_seed(int k, uint8_t *buf, size_t cap);

/** How often each status (index) was returned by nhtrack_step / nhtrack_evaluate in
 *  this process; *n receives the length of the array. */
const unsigned long *nhtrack_fuzz_status_counts(int *n);

#endif /* NHTRACK_FUZZ_H */
