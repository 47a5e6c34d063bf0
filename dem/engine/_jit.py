"""JIT flags of the Numba engine, defined once, and the thread setting (internal).

``fastmath`` stays off: it lets LLVM assume no NaN, which would remove the
blow-up checks, and it changes results between machines.
"""

JIT = dict(cache=True, error_model="numpy", boundscheck=False)
PJIT = dict(JIT, parallel=True)


def variant(py_func, suffix: str, parallel: bool, **constants):
    """Compile ``py_func`` again under another name, with module constants overridden.

    Kernels read compile-time switches (e.g. ``WITH_ROLLING``) from their module
    globals, which Numba freezes at compile time, so a variant is a copy of the
    function with its own globals. It gets its own qualified name because
    Numba's on-disk cache is keyed by qualified name and line: a variant of the
    same function object would load another variant's build.
    """
    import types

    import numba

    glb = dict(py_func.__globals__)
    glb.update(constants)
    g = types.FunctionType(py_func.__code__, glb, py_func.__name__ + suffix,
                           py_func.__defaults__, py_func.__closure__)
    g.__qualname__ = py_func.__qualname__ + suffix
    g.__module__ = py_func.__module__
    g.__doc__ = py_func.__doc__
    return numba.njit(**(PJIT if parallel else JIT))(g)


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
