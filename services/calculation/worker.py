"""Each calculation request in a child process of its own, held to a CPU budget and a wall-clock limit.

A mission within the input's bounds can still ask for minutes of work (20,000 waypoints flown one by one,
or a 30 km circle), and numpy or the planner may sit inside one call for all of it. So the service
never computes in its own process: it forks a child from a fork server (started once, with the
calculation already imported; forking it costs milliseconds, and it holds none of the bus's threads),
sets the child's ``RLIMIT_CPU`` to the budget and waits at most the wall limit. A child that runs out
is killed by the kernel (or by the wait), and the requester gets an :class:`~shared.errors.InputError`
naming the budget; the service goes on serving the other requests, which run beside it
(``CalculationSettings.workers``).
"""

from __future__ import annotations

import math
import multiprocessing
import multiprocessing.connection
import resource
import signal
import threading
from typing import Any

from services.calculation.reply import compute_reply
from shared.errors import InputError

__all__ = ["BudgetExceeded", "run_budgeted", "warm"]

_PRELOAD = ["services.calculation.worker"]
"""What the fork server imports once, so that each child starts with the calculation loaded."""
_lock = threading.Lock()
_context: Any = None


class BudgetExceeded(InputError):
    """A calculation stopped for using its whole CPU budget or wall-clock limit."""


def _fork_server() -> Any:
    global _context
    with _lock:
        if _context is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(_PRELOAD)
            _context = ctx
        return _context


def warm() -> None:
    """Start the fork server now (it imports the calculation, a few CPU-seconds), so that the first
    request does not wait for it."""
    _fork_server()
    import multiprocessing.forkserver

    multiprocessing.forkserver.ensure_running()


def _child(conn: multiprocessing.connection.Connection, budget_s: float, payload: tuple[Any, ...]) -> None:
    seconds = max(1, math.ceil(budget_s))
    resource.setrlimit(resource.RLIMIT_CPU, (seconds, seconds + 1))  # SIGXCPU, then SIGKILL a second later
    try:
        conn.send(("ok", compute_reply(*payload)))
    except InputError as exc:
        conn.send(("input", str(exc)))
    except Exception as exc:  # a bug: the requester gets its name, the service logs it
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_budgeted(payload: tuple[Any, ...], *, budget_s: float, wall_s: float) -> bytes:
    """``compute_reply(*payload)`` in a child process; its reply (JSON bytes).

    Raises
    ------
    BudgetExceeded
        The child used ``budget_s`` of CPU time or ran ``wall_s`` seconds.
    InputError
        The mission cannot be computed (the calculation's own message).
    RuntimeError
        The calculation failed otherwise (a bug), or the child died without a word.
    """
    ctx = _fork_server()
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(send, budget_s, payload), daemon=True)
    child.start()
    send.close()
    message = None
    try:
        over_time = not receive.poll(wall_s)  # an answer, or the pipe closed by the child's end
        if not over_time:
            message = receive.recv()
    except EOFError:
        pass  # it died before answering: its exit code says why
    finally:
        receive.close()
    if over_time:
        child.kill()
    child.join(5.0)
    if message is not None:
        status, body = message
        if status == "ok":
            return body
        if status == "input":
            raise InputError(body)
        raise RuntimeError(body)
    if over_time:
        raise BudgetExceeded(
            f"the calculation did not finish within {wall_s:g} s and was stopped (its CPU budget is "
            f"{budget_s:g} s; a busy machine takes longer): raise calculation.wall_limit_s")
    if child.exitcode in (-signal.SIGXCPU, -signal.SIGKILL):
        raise BudgetExceeded(
            f"the calculation used its whole CPU budget ({budget_s:g} s) and was stopped: give larger "
            "sampling distances or fewer inspections, or raise calculation.cpu_budget_s")
    raise RuntimeError(f"the calculation process died (exit code {child.exitcode}) without an answer")
