"""`Finding`: one problem found in a motion, located by file, line and column."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Finding:
    """A problem in a motion folder.

    ``file`` is the file name inside the motion folder (None for the folder itself); ``line`` is
    1-based with line 1 the header; ``column`` is the 1-based cell number. Either may be None
    where a position does not apply.
    """

    code: str
    file: str | None
    line: int | None
    column: int | None
    message: str
    severity: Severity = "error"

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data.pop("severity")
        return data

    def where(self) -> str:
        parts = [p for p in (self.file, None if self.line is None else f"line {self.line}",
                             None if self.column is None else f"column {self.column}") if p]
        return ", ".join(parts)

    def __str__(self) -> str:
        where = self.where()
        return f"{where}: {self.message}" if where else self.message
