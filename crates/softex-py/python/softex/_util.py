"""Helpers the extension calls: values of a scene dict that ``json`` does not know."""

from __future__ import annotations

from typing import Any


def json_default(value: Any) -> Any:
    """A numpy array or scalar (anything with ``tolist``) as plain lists and numbers, for
    ``Scene.from_dict``."""
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(
        f"a scene dict holds {type(value).__name__!s} {value!r}; scene values are numbers, strings, "
        "booleans, lists and dicts"
    )
