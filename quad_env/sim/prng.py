"""Per-env random streams inside compiled loops: SplitMix64 and the Marsaglia–Tsang ziggurat normal.

The turbulence needs a dozen normals per env and control step; drawing them from one NumPy
generator per env costs more than the physics. Each env instead keeps a 64-bit SplitMix64
state (G. Steele, D. Lea, C. Flood, "Fast splittable pseudorandom number generators",
OOPSLA 2014; Vigna's reference constants), seeded at every reset from the env's own
``np_random``, and turns its outputs into standard normals with the 128-layer ziggurat of
G. Marsaglia, W. W. Tsang, "The ziggurat method for generating random variables", J. Stat.
Softw. 5(8), 2000 (the 32-bit variant, its tables built here at import).
"""

from __future__ import annotations

import math

import numpy as np

from quad_env.infra.jit import njit, njit_inline

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S32, _S11 = (np.uint64(k) for k in (30, 27, 31, 32, 11))


def _tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """kn, wn, fn of the 128-layer ziggurat (Marsaglia & Tsang 2000, zigset)."""
    m1 = 2147483648.0
    dn = tn = 3.442619855899
    vn = 9.91256303526217e-3
    kn, wn, fn = np.zeros(128), np.zeros(128), np.zeros(128)
    q = vn / math.exp(-0.5 * dn * dn)
    kn[0], kn[1] = (dn / q) * m1, 0.0
    wn[0], wn[127] = q / m1, dn / m1
    fn[0], fn[127] = 1.0, math.exp(-0.5 * dn * dn)
    for i in range(126, 0, -1):
        dn = math.sqrt(-2.0 * math.log(vn / dn + math.exp(-0.5 * dn * dn)))
        kn[i + 1] = (dn / tn) * m1
        tn = dn
        fn[i] = math.exp(-0.5 * dn * dn)
        wn[i] = dn / m1
    return kn, wn, fn


ZIG_K, ZIG_W, ZIG_F = _tables()
_R = 3.442619855899  # start of the tail


@njit_inline
def next_u64(state, i):  # pragma: no cover - compiled
    """The next 64-bit output of SplitMix64 stream ``state[i]`` (advanced in place)."""
    z = state[i] + _GOLDEN
    state[i] = z
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit_inline
def uniform(state, i):  # pragma: no cover - compiled
    """A uniform number in (0, 1) from stream ``state[i]``."""
    return ((next_u64(state, i) >> _S11) + 0.5) * (1.0 / 9007199254740992.0)


@njit_inline
def _signed32(state, i):  # pragma: no cover - compiled
    h = np.int64(next_u64(state, i) >> _S32)
    return h - 4294967296 if h >= 2147483648 else h


@njit_inline
def normal(state, i):  # pragma: no cover - compiled
    """A standard normal from stream ``state[i]`` (ziggurat; ~99 % take the first branch)."""
    hz = _signed32(state, i)
    iz = hz & 127
    if abs(hz) < ZIG_K[iz]:
        return hz * ZIG_W[iz]
    while True:  # Marsaglia & Tsang's nfix
        x = hz * ZIG_W[iz]
        if iz == 0:  # the tail beyond r
            while True:
                x = -math.log(uniform(state, i)) / _R
                y = -math.log(uniform(state, i))
                if y + y >= x * x:
                    break
            return _R + x if hz > 0 else -_R - x
        if ZIG_F[iz] + uniform(state, i) * (ZIG_F[iz - 1] - ZIG_F[iz]) < math.exp(-0.5 * x * x):
            return x
        hz = _signed32(state, i)
        iz = hz & 127
        if abs(hz) < ZIG_K[iz]:
            return hz * ZIG_W[iz]


@njit
def normals(state, i, out):  # pragma: no cover - compiled
    """Fill ``out`` (1-D) with standard normals of stream ``state[i]`` (for tests)."""
    for k in range(out.shape[0]):
        out[k] = normal(state, i)
