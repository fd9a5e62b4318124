"""The deadline harness of the bad-input tests (tests/test_bad_input_*.py).

A call runs in a daemon thread and is waited for at most ``DEADLINE_S``: a hang fails its
test instead of stalling CI (the thread is left behind; being a daemon it does not keep the
session alive). Every bad-input case takes well under a second once the kernels are compiled.
"""

import re
import threading

from superstat import InputError

DEADLINE_S = 30.0


def run_with_deadline(call, seconds: float = DEADLINE_S) -> tuple[str, object]:
    """("hang", None) past the deadline, else ("returned", value) or ("raised", error)."""
    result = {}

    def target():
        try:
            result["returned"] = call()
        except BaseException as error:  # classified by the caller
            result["raised"] = error

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(seconds)
    if worker.is_alive():
        return "hang", None
    return next(iter(result.items()))


def names(message: str, parameter: str) -> bool:
    """Whether ``message`` names ``parameter`` as a word (not inside ``x.parameter`` or
    ``parameters``)."""
    return re.search(rf"(?<![\w.]){re.escape(parameter)}(?!\w)", message) is not None


def verdict(call, parameter: str, seconds: float = DEADLINE_S) -> tuple[str, object]:
    """("clear", error) for an :class:`InputError` that names ``parameter``; else
    ("obscure", error) for any other error, ("silent", value) for an answer, or
    ("hang", None)."""
    kind, value = run_with_deadline(call, seconds)
    if kind == "raised":
        clear = isinstance(value, InputError) and names(str(value), parameter)
        return ("clear" if clear else "obscure"), value
    return ("silent" if kind == "returned" else "hang"), value
