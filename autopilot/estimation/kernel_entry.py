"""A numba kernel's own compiled entry point, for a hot caller that passes exactly its types."""
from __future__ import annotations


def entry_point(kernel):
    """The compiled function's own entry point: `kernel` called without the dispatcher's per-call
    resolution of the argument types (about 0.35 µs of a 10-argument call), for the one caller
    that passes exactly the compiled types (a C-contiguous float64 array, floats, bools). Falls
    back to the dispatcher where numba does not expose it, or where the kernel has several
    compiled signatures (the dispatcher then chooses)."""
    overloads = list(getattr(kernel, "overloads", {}).values())
    return getattr(overloads[0], "entry_point", kernel) if len(overloads) == 1 else kernel
