"""The project's pseudo-random numbers: one small published generator, the same in Python and in C.

The environment (turbulence) and sensors FMUs of both backends draw from
this generator (the turbulence a stream's successive normals, the sensors
counter-based draws, below), so that a pythonfmu FMU and its native (C) twin
(``fmus/native/c/random_stream.{h,c}``, written to the same rules) give the
same numbers, bit for bit.

Generator
---------
* **SplitMix64** (Steele, Lea and Flood 2014; Vigna's ``splitmix64.c``):
  state ``x``; ``x += 0x9E3779B97F4A7C15``, output
  ``z = (x ^ x >> 30) * 0xBF58476D1CE4E5B9``,
  ``z = (z ^ z >> 27) * 0x94D049BB133111EB``, ``z ^ z >> 31`` (mod 2^64).
  Used for seeding only.
* **xoshiro256\\*\\*** 1.0 (Blackman and Vigna 2018, ``xoshiro256starstar.c``):
  256-bit state ``s[0..3]``; output ``rotl(s1 * 5, 7) * 9``, then the
  linear update of the reference code.

Streams
-------
A stream is named by (``seed``, ``stream``, ``index``), three integers in
[0, 2^64): the environment FMU uses (seed, 1, 0), sensor ``i`` of the
sensors FMU (seed, 2, i) (:data:`ENVIRONMENT_STREAM`,
:data:`SENSORS_STREAM`). Its key is ``k = m(m(m(seed) ^ stream) ^ index)``
with ``m(x)`` the first SplitMix64 output from state ``x``; the xoshiro
state is the first four SplitMix64 outputs from state ``k`` (the authors'
recommended seeding; four outputs of the bijective mixer cannot all be 0).

Counter-based draws (the sensors)
---------------------------------
A sensor's noise must not depend on how often a host reads the FMU, so
its samples are not the successive normals of one stream: sample ``c``
of stream (seed, stream, index), ``c`` an integer in [0, 2^64) (the
*counter*), is the first normal of a fresh xoshiro256** state whose
SplitMix64 seed is ``m(k ^ c)``, ``k`` the stream's key above (the state
is the first four SplitMix64 outputs from ``m(k ^ c)``, as for a stream;
the second normal of the polar pair is discarded). So each draw is a
pure function of (seed, stream, index, counter) (:func:`counter_normal`),
``m`` being a bijection distinct counters give distinct states, and the
draws of a stream's counters are independent standard normals as far
as the tests can tell (tests/test_random_stream.py). A real number ``x``
is made a counter by :func:`float_counter`: the IEEE-754 binary64 bits of
``x + 0.0`` as an unsigned integer (``+ 0.0`` makes -0.0 and +0.0 one
counter), exact in Python (``struct``) and C (``memcpy``).

Numbers drawn
-------------
* uniform double in [0, 1): the top 53 bits of the next output,
  ``(x >> 11) * 2^-53``;
* standard normal: Marsaglia's polar method, both numbers of each pair
  used, in order: draw ``u = 2 U1 - 1``, ``v = 2 U2 - 1`` until
  ``0 < s = u^2 + v^2 < 1``; with ``f = sqrt(-2 log(s) / s)`` the next
  normal is ``u f`` and the one after it ``v f``. Only ``log`` and
  ``sqrt`` of the C library are used (``sqrt`` is exact in IEEE 754;
  Python's ``math.log`` calls the same C ``log`` as the native FMU on the
  same machine).
"""
import math
import struct

MASK64 = (1 << 64) - 1
GOLDEN_GAMMA = 0x9E3779B97F4A7C15
TWO_POW_M53 = 2.0 ** -53
ENVIRONMENT_STREAM = 1      # stream id of the environment FMU's turbulence (index 0)
SENSORS_STREAM = 2          # stream id of the sensors FMU (index: the sensor's position in models.sensors.SENSED)


def splitmix64(state):
    """One SplitMix64 step: (next state, output), both ints in [0, 2^64)."""
    state = (state + GOLDEN_GAMMA) & MASK64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    return state, z ^ (z >> 31)


def stream_key(seed, stream, index):
    """The SplitMix64 seed of stream (seed, stream, index): m(m(m(seed) ^ stream) ^ index)."""
    for name, v in (("seed", seed), ("stream", stream), ("index", index)):
        if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MASK64:
            raise ValueError(f"random stream {name}: must be an integer in [0, 2^64), got {v!r}")
    key = splitmix64(seed)[1]
    key = splitmix64(key ^ stream)[1]
    return splitmix64(key ^ index)[1]


def float_counter(x):
    """The counter of a real number x: the IEEE-754 binary64 bits of ``x + 0.0``, int in [0, 2^64)."""
    return struct.unpack("<Q", struct.pack("<d", float(x) + 0.0))[0]


def _state_words(key):
    """The xoshiro256** state of SplitMix64 seed ``key``: its first four outputs (list of 4 ints)."""
    words = []
    for _ in range(4):
        key, out = splitmix64(key)
        words.append(out)
    return words


def counter_normal(key, counter):
    """The standard normal of sample ``counter`` of the stream whose key is ``key`` (see the module text).

    Parameters
    ----------
    key : int in [0, 2^64), the stream's key, :func:`stream_key` (seed, stream, index)
    counter : int in [0, 2^64), the sample's counter

    Returns
    -------
    float, the first normal (polar method) of the xoshiro256** state seeded from ``m(key ^ counter)``
    """
    bits = Xoshiro256StarStar(_state_words(splitmix64(key ^ counter)[1]))
    while True:
        u = 2.0 * ((bits.next_u64() >> 11) * TWO_POW_M53) - 1.0
        v = 2.0 * ((bits.next_u64() >> 11) * TWO_POW_M53) - 1.0
        s = u * u + v * v
        if 0.0 < s < 1.0:
            return u * math.sqrt(-2.0 * math.log(s) / s)


class Xoshiro256StarStar:
    """xoshiro256** 1.0 on a given state (four ints in [0, 2^64), not all zero)."""

    __slots__ = ("s0", "s1", "s2", "s3")

    def __init__(self, state):
        state = [int(v) & MASK64 for v in state]
        if len(state) != 4 or not any(state):
            raise ValueError("xoshiro256** state: four 64-bit words, not all zero")
        self.s0, self.s1, self.s2, self.s3 = state

    def next_u64(self):
        """The next 64-bit output, int in [0, 2^64)."""
        s0, s1, s2, s3 = self.s0, self.s1, self.s2, self.s3
        x = (s1 * 5) & MASK64
        result = ((((x << 7) | (x >> 57)) & MASK64) * 9) & MASK64
        t = (s1 << 17) & MASK64
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        s3 = ((s3 << 45) | (s3 >> 19)) & MASK64
        self.s0, self.s1, self.s2, self.s3 = s0, s1, s2, s3
        return result


class RandomStream:
    """Uniform and standard normal doubles of one stream (seed, stream, index); see the module text.

    Parameters
    ----------
    seed : int, >= 0 (the scenario's seed)
    stream : int, >= 0, which user (:data:`ENVIRONMENT_STREAM`, :data:`SENSORS_STREAM`)
    index : int, >= 0, which one of that user's streams (a sensor's index)
    """

    def __init__(self, seed, stream=0, index=0):
        self.bits = Xoshiro256StarStar(_state_words(stream_key(seed, stream, index)))
        self._spare = None

    def uniform(self):
        """Next uniform double in [0, 1) (top 53 bits)."""
        return (self.bits.next_u64() >> 11) * TWO_POW_M53

    def normal(self):
        """Next standard normal double (polar method, pairs used in order)."""
        spare = self._spare
        if spare is not None:
            self._spare = None
            return spare
        uniform = self.uniform
        while True:
            u = 2.0 * uniform() - 1.0
            v = 2.0 * uniform() - 1.0
            s = u * u + v * v
            if 0.0 < s < 1.0:
                break
        f = math.sqrt(-2.0 * math.log(s) / s)
        self._spare = v * f
        return u * f

    def normals(self, n):
        """The next ``n`` standard normals, a list of floats."""
        normal = self.normal
        return [normal() for _ in range(int(n))]
