"""softex.SceneError: a scene that could not be read, with where and why."""

from __future__ import annotations


class SceneError(ValueError):
    """A scene that could not be read: the file, line, column, field and what is wrong.

    ``str(e)`` is the full message as ``softex check`` prints it, the offending line of the
    scene quoted and underlined::

        droplets.toml:4:10: error: in `key[0].radius`: must be > 0, got -1
          |
        4 | radius = -1
          |          ^^

    Attributes:
        path: the scene's name, as given (a file name, ``"<string>"``, ``"<dict>"``).
        line: 1-based line of the offending text; 0 when the error has no position.
        column: 1-based column, in characters; 0 when the error has no position.
        field: the field's path, e.g. ``"key[1].radius"``; ``""`` for the whole document.
        message: what is wrong and what is allowed, without the location.

    A ``ValueError``: ``except ValueError`` catches it too.
    """

    path: str
    line: int
    column: int
    field: str
    message: str

    def __init__(
        self, text: str, path: str = "", line: int = 0, column: int = 0, field: str = "", message: str = ""
    ) -> None:
        super().__init__(text)
        self.path = path
        self.line = line
        self.column = column
        self.field = field
        self.message = message or text

    def __reduce__(self):
        return (type(self), (str(self), self.path, self.line, self.column, self.field, self.message))
