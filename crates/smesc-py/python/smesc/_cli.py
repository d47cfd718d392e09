"""The ``smesc`` command that installing the package puts on ``PATH``: the command-line tool
itself, linked into the extension module, so it is the same program, and the same version, as
the package.

Only this console script calls it: the tool may end the process with its own exit code
(``smesc loop`` stopped by a signal exits 130), which no ``import smesc`` ever does.
"""

from __future__ import annotations

import signal
import sys
from typing import List, Optional


def main(argv: Optional[List[str]] = None) -> None:
    """Runs ``smesc`` with ``argv`` (``sys.argv`` by default, the program's name first) and exits
    with its exit code."""
    from ._smesc import _cli_main

    args = list(sys.argv if argv is None else argv)
    # Signals as the binary has them: Python's SIGINT handler would only set a flag that nothing
    # reads while the tool runs. With the default action Ctrl-C ends a command as it ends the
    # binary, and `smesc loop` installs its own handler (a safe stop) over it. A SIGINT the
    # process was started ignoring (a background job of a shell) stays ignored, as there.
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(_cli_main(args))


if __name__ == "__main__":  # pragma: no cover - `python -m smesc._cli`
    main()
