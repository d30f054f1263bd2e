"""The ``fwca`` command line: argument parsing only; one module per command group."""
# The built-in _signal, not signal (which imports enum: tens of milliseconds of the window below).
import _signal
import sys


def _load():
    """Import the command line with Ctrl-C held: the modules it loads (numpy, pyarrow, JSBSim: up to a
    second) would print a traceback, or turn the interrupt into an ImportError (numpy's C extension)."""
    got = []
    try:
        if _signal.getsignal(_signal.SIGINT) is not _signal.default_int_handler:
            raise ValueError("Ctrl-C is not the default's here (ignored, or a caller's handler)")
        _signal.signal(_signal.SIGINT, lambda signum, frame: got.append(signum))
    except ValueError:  # not the main thread, or not ours to handle
        from fwca_fdm.cli import main as module
        return module
    try:
        from fwca_fdm.cli import main as module
    finally:
        _signal.signal(_signal.SIGINT, _signal.default_int_handler)
    if got:  # the same line and status as an interrupted command
        sys.stderr.write("fwca: interrupted\n")
        raise SystemExit(130)
    return module


_main = _load()
build_parser, main = _main.build_parser, _main.main

__all__ = ["build_parser", "main"]
