"""Where a key of a TOML document is written: ``tomllib`` gives values, not positions.

A light line scanner over the source text: it understands table headers, arrays of tables
and (dotted, quoted) keys at the start of a line, which is where every key of a
configuration file sits. Keys inside inline tables resolve to the line of their parent.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

KeyPath = tuple[str | int, ...]

_BARE_OR_QUOTED = r'(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|\'[^\']*\')'
_DOTTED = rf"{_BARE_OR_QUOTED}(?:\s*\.\s*{_BARE_OR_QUOTED})*"
_ARRAY_HEADER = re.compile(rf"^\s*\[\[\s*({_DOTTED})\s*\]\]")
_TABLE_HEADER = re.compile(rf"^\s*\[\s*({_DOTTED})\s*\]")
_KEY_LINE = re.compile(rf"^\s*({_DOTTED})\s*=")
_PART = re.compile(_BARE_OR_QUOTED)


def _split_dotted(text: str) -> list[str]:
    parts = []
    for match in _PART.finditer(text):
        part = match.group(0)
        if part[0] in "\"'":
            part = part[1:-1]
        parts.append(part)
    return parts


class KeyLocator:
    """Maps key paths such as ``("devices", 1, "rotation")`` to 1-based line numbers."""

    def __init__(self, text: str) -> None:
        self._lines: dict[KeyPath, int] = {}
        self._scan(text)

    def line_of(self, path: Sequence[str | int]) -> int | None:
        """The line of ``path``, or of its nearest written ancestor; None if unknown."""
        key = tuple(path)
        while key:
            if key in self._lines:
                return self._lines[key]
            key = key[:-1]
        return None

    def _scan(self, text: str) -> None:
        array_counts: dict[KeyPath, int] = {}
        current: KeyPath = ()
        in_multiline = ""
        for number, line in enumerate(text.splitlines(), start=1):
            if in_multiline:
                if line.count(in_multiline) % 2 == 1:
                    in_multiline = ""
                continue
            if match := _ARRAY_HEADER.match(line):
                parts = _split_dotted(match.group(1))
                base = (*self._resolve(parts[:-1], array_counts), parts[-1])
                array_counts[base] = array_counts.get(base, -1) + 1
                current = (*base, array_counts[base])
                self._remember(base, number)
                self._remember(current, number)
            elif match := _TABLE_HEADER.match(line):
                current = self._resolve(_split_dotted(match.group(1)), array_counts)
                self._remember(current, number)
            elif match := _KEY_LINE.match(line):
                parts = _split_dotted(match.group(1))
                for depth in range(1, len(parts) + 1):
                    self._remember((*current, *parts[:depth]), number)
                rest = line[match.end() :]
                for quote in ('"""', "'''"):
                    if rest.count(quote) % 2 == 1:
                        in_multiline = quote

    @staticmethod
    def _resolve(parts: list[str], array_counts: dict[KeyPath, int]) -> KeyPath:
        """A header's path, with the current index inserted after each array of tables."""
        path: KeyPath = ()
        for part in parts:
            path = (*path, part)
            if path in array_counts:
                path = (*path, array_counts[path])
        return path

    def _remember(self, path: KeyPath, number: int) -> None:
        self._lines.setdefault(path, number)


def format_path(path: Sequence[str | int]) -> str:
    """``("devices", 1, "rotation")`` -> ``devices[1].rotation``."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else part
    return text or "(top level)"
