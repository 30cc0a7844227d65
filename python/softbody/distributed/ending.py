"""How a rank ends when the job is ended under it: mpirun answers Ctrl-C, or a rank that
died, by sending SIGTERM to every other rank, which Python's default would end without a
word. A rank that is told so says which rank it is and at what step, then exits with
the usual status (128 + SIGTERM). Saves are whole whatever the moment (savefile.write)."""

from __future__ import annotations

import os
import signal
import sys
import threading
import weakref


def say_how_it_ended(sim) -> None:
    """Installs the SIGTERM message for ``sim``'s rank, where nobody else handles it."""
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return
    ref = weakref.ref(sim)

    def ended(signum, frame) -> None:
        live = ref()
        who = "a rank" if live is None else f"rank {live.rank} of {live.size}"
        when = "" if live is None else f" at step {live.step_count}"
        sys.stderr.write(
            f"softbody: {who} was ended by SIGTERM{when} (mpirun ends every rank on "
            "Ctrl-C or when one rank dies); files written by save() are whole\n"
        )
        sys.stderr.flush()
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, ended)
