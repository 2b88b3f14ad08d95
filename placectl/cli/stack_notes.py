"""What ``placectl workers`` and ``status`` add when they run against the local stack of ``placectl up``:
one line for each of its services that is not running (placectl.up_state), and the same lines at the end
of an "unreachable" error (the router or the gateway being restarted, or given up on)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from placectl.cli.common import note
from placectl.errors import UnavailableError
from placectl.up_state import down_lines, local_stack_state


def stack_down_lines(connect: str | None) -> list[str]:
    """``down_lines`` of the ``placectl up`` behind ``connect`` (None: the default endpoint); [] if none."""
    state = local_stack_state(connect)
    return [] if state is None else down_lines(state)


def print_down_lines(lines: list[str], *, to_stdout: bool) -> None:
    """Each line prefixed ``placectl up:``: on stdout beside a table, on stderr beside --json data."""
    for line in lines:
        text = f"placectl up: {line}"
        if to_stdout:
            print(text)
        else:
            note(text)


@contextlib.contextmanager
def unreachable_with_down_lines(connect: str | None) -> Iterator[None]:
    """An UnavailableError raised in the block, with what the local ``placectl up`` says is down appended."""
    try:
        yield
    except UnavailableError as err:
        lines = stack_down_lines(connect)
        if not lines:
            raise
        raise UnavailableError(f"{err}; placectl up says: {'; '.join(lines)}") from None
