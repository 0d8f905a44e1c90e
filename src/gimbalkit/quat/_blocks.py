"""Component views and blockwise evaluation of the batch kernels of :mod:`gimbalkit.quat`."""

from __future__ import annotations

import math

import numpy as np


def norm2(q: np.ndarray) -> np.ndarray:
    # einsum reads the rows once without the (..., 4) temporary that q*q would allocate.
    return np.einsum("...i,...i->...", q, q)


def split(a: np.ndarray):
    """Component views of the last axis (no copies)."""
    return tuple(a[..., i] for i in range(a.shape[-1]))


def stack(shape, *comps) -> np.ndarray:
    out = np.empty(tuple(shape) + (len(comps),), dtype=np.float64)
    for i, c in enumerate(comps):
        out[..., i] = c
    return out


#: Rows per block in :func:`blockwise`. 8192 rows keep every temporary of a kernel
#: (64 KiB each) in L2 cache, which halves the time of a 1e6-row product against
#: whole-array expressions that stream each temporary through main memory.
BLOCK = 8192


def blockwise(kernel, lead, width, *ins):
    """Evaluate ``kernel(out, *ins)`` into a new ``lead + (width,)`` array.

    ``kernel`` reads components as ``a[..., i]`` and writes ``out[..., j]``. Small
    inputs run in one call with numpy broadcasting; large ones are broadcast, flattened
    to rows and run in blocks of :data:`BLOCK` rows, so the kernel's temporaries stay
    in cache.
    """
    lead = tuple(lead)
    n = math.prod(lead)
    if n <= 2 * BLOCK:
        out = np.empty(lead + (width,), dtype=np.float64)
        kernel(out, *ins)
        return out
    flat = [np.broadcast_to(a, lead + a.shape[-1:]).reshape(n, a.shape[-1]) for a in ins]
    out = np.empty((n, width), dtype=np.float64)
    for start in range(0, n, BLOCK):
        stop = start + BLOCK
        kernel(out[start:stop], *(f[start:stop] for f in flat))
    return out.reshape(lead + (width,))
