"""What a study gets when its Dask cluster fails under it: one line, not the client's traceback.

:meth:`mixopt.harness.runner.Study.run` with ``scheduler=`` maps the runs onto a Dask cluster;
if the scheduler goes away mid-study the futures are cancelled and the client logs its
reconnection attempts as tracebacks. The runner turns that into :class:`SchedulerLost` (the
finished runs are on disk already) and mutes the client's log for the study's duration.
"""

from __future__ import annotations

import contextlib
import logging

__all__ = ["SchedulerLost", "is_connection_error", "quiet_client_log"]


class SchedulerLost(RuntimeError):
    """The Dask scheduler went away in the middle of a study; the message is one line."""

    def __init__(self, address: str, cause: BaseException):
        self.address = address
        first = str(cause).splitlines()[0] if str(cause) else ""
        super().__init__(f"lost the Dask scheduler {address} in the middle of the study "
                         f"({type(cause).__name__}{': ' + first[:160] if first else ''})")


@contextlib.contextmanager
def quiet_client_log():
    """Dask's client logs a lost scheduler as a traceback at ERROR level (while it tries to
    reconnect); for the study it is one :class:`SchedulerLost` line, so that log is muted for the
    study's duration (CRITICAL still shows)."""
    log = logging.getLogger("distributed.client")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


def is_connection_error(e: BaseException) -> bool:
    from distributed.comm.core import CommClosedError

    return isinstance(e, (CommClosedError, OSError, TimeoutError)) or type(e).__name__.endswith("CancelledError")
