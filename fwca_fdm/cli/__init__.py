"""The ``fwca`` command line: argument parsing only; one module per command group."""
import signal
import sys
import threading


def _load():
    """Import the command line with Ctrl-C held: the modules it loads (numpy, pyarrow, JSBSim: up to a
    second) would print a traceback, or turn the interrupt into an ImportError (numpy's C extension)."""
    if threading.current_thread() is not threading.main_thread() \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        from fwca_fdm.cli import main as module  # not the terminal's Ctrl-C to handle here
        return module
    got = []
    signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        from fwca_fdm.cli import main as module
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if got:  # the same line and status as an interrupted command
        sys.stderr.write("fwca: interrupted\n")
        raise SystemExit(130)
    return module


_main = _load()
build_parser, main = _main.build_parser, _main.main

__all__ = ["build_parser", "main"]
