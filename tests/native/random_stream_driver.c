/* Test driver of fmus/native/c/random_stream.c (tests/test_random_stream.py): prints, one a line,
 *
 *     driver SEED STREAM INDEX N
 *
 * N raw xoshiro256** outputs (hexadecimal) of stream (SEED, STREAM, INDEX), then N uniforms and N
 * normals of a fresh stream (SEED, STREAM, INDEX) in C99's exact hexadecimal floating format (%a), then
 * N counter-based normals of that stream at the counters 0 .. N-1 and N at the counters of the times
 * t_k = 2 + k 0.01 (rs_float_counter, k = 1 .. N: a sensor's sample keys for period 0), also in %a. */
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>

#include "random_stream.h"

int main(int argc, char **argv)
{
    RandomStream r;
    uint64_t seed, stream, index, key;
    long n, k;
    if (argc != 5) {
        fprintf(stderr, "usage: driver SEED STREAM INDEX N\n");
        return 2;
    }
    seed = strtoull(argv[1], NULL, 10);
    stream = strtoull(argv[2], NULL, 10);
    index = strtoull(argv[3], NULL, 10);
    n = atol(argv[4]);
    rs_init(&r, seed, stream, index);
    for (k = 0; k < n; k++) printf("%016" PRIx64 "\n", rs_next_u64(&r));
    rs_init(&r, seed, stream, index);
    for (k = 0; k < n; k++) printf("%a\n", rs_uniform(&r));
    for (k = 0; k < n; k++) printf("%a\n", rs_normal(&r));
    key = rs_stream_key(seed, stream, index);
    for (k = 0; k < n; k++) printf("%a\n", rs_counter_normal(key, (uint64_t)k));
    for (k = 1; k <= n; k++) printf("%a\n", rs_counter_normal(key, rs_float_counter(2.0 + (double)k * 0.01)));
    return 0;
}
