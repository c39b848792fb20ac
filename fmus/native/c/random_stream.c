/* See random_stream.h; the operations follow models/random_stream.py one for one. */
#include <math.h>
#include <string.h>

#include "random_stream.h"

uint64_t rs_splitmix64(uint64_t *state)
{
    uint64_t z = (*state += UINT64_C(0x9E3779B97F4A7C15));
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static uint64_t first_output(uint64_t x)
{
    return rs_splitmix64(&x);
}

uint64_t rs_stream_key(uint64_t seed, uint64_t stream, uint64_t index)
{
    return first_output(first_output(first_output(seed) ^ stream) ^ index);
}

void rs_init_key(RandomStream *r, uint64_t key)
{
    int i;
    for (i = 0; i < 4; i++) r->s[i] = rs_splitmix64(&key);
    r->spare = 0.0;
    r->has_spare = 0;
}

void rs_init(RandomStream *r, uint64_t seed, uint64_t stream, uint64_t index)
{
    rs_init_key(r, rs_stream_key(seed, stream, index));
}

uint64_t rs_float_counter(double x)
{
    uint64_t bits;
    x = x + 0.0;
    memcpy(&bits, &x, sizeof bits);
    return bits;
}

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

uint64_t rs_next_u64(RandomStream *r)
{
    uint64_t *s = r->s;
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double rs_uniform(RandomStream *r)
{
    return (double)(rs_next_u64(r) >> 11) * 0x1.0p-53;
}

double rs_normal(RandomStream *r)
{
    double u, v, s, f;
    if (r->has_spare) {
        r->has_spare = 0;
        return r->spare;
    }
    do {
        u = 2.0 * rs_uniform(r) - 1.0;
        v = 2.0 * rs_uniform(r) - 1.0;
        s = u * u + v * v;
    } while (!(0.0 < s && s < 1.0));
    f = sqrt(-2.0 * log(s) / s);
    r->spare = v * f;
    r->has_spare = 1;
    return u * f;
}

double rs_counter_normal(uint64_t key, uint64_t counter)
{
    RandomStream r;
    rs_init_key(&r, first_output(key ^ counter));
    return rs_normal(&r);       /* the first of the pair; the spare dies with r */
}
