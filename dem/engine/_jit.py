"""JIT flags of the Numba engine, defined once, and the thread setting (internal).

``fastmath`` stays off: it lets LLVM assume no NaN, which would remove the
blow-up checks, and it changes results between machines.
"""

JIT = dict(cache=True, error_model="numpy", boundscheck=False)
PJIT = dict(JIT, parallel=True)


def set_threads(threads: int | None) -> int:
    """Set the engine's thread count (None: all of Numba's); returns the count in use."""
    import numba

    if threads is not None:
        numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))
    return numba.get_num_threads()


def threading_layer() -> str:
    import numba

    try:
        return numba.threading_layer()
    except ValueError:  # no parallel region has run yet
        return "unset"
