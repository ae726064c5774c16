"""The brace-delimited grammar shared by Poser files (CR2, CRZ, PZ2, ...).

A file is one or more top-level ``{ ... }`` blocks of statements (real pose
files carry a second ``{ version ... figure { } }`` block; files are also
concatenated); their statements are read as one block, in file order; a statement is a keyword and
its arguments, optionally followed by a block of its own. Arguments may run
over several lines: a line that starts with a number or with a ``NAME:N``
reference continues the previous statement (``addChild lHand:2`` / ``lForeArm:2``,
the 32 numbers of ``sphereMatsRaw``). CRLF or LF, any whitespace.
"""
from __future__ import annotations

import gc
import os
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

from ..errors import ReadError

_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


@dataclass(slots=True)
class Node:
    """One statement: ``key args... [{ children }]``; ``line`` is where it starts (1-based)."""

    key: str
    args: list[str]
    line: int
    children: list["Node"] | None = None
    _index: dict[str, list["Node"]] | None = field(default=None, repr=False)

    def _lookup(self) -> dict[str, list["Node"]]:
        if self._index is None:
            index: dict[str, list[Node]] = {}
            for child in self.children or []:
                index.setdefault(child.key, []).append(child)
            self._index = index
        return self._index

    def first(self, key: str) -> "Node | None":
        """The first child statement called ``key``."""
        found = self._lookup().get(key)
        return found[0] if found else None

    def all(self, key: str) -> list["Node"]:
        """Every child statement called ``key``, in file order."""
        return list(self._lookup().get(key, []))

    def __iter__(self) -> Iterator["Node"]:
        return iter(self.children or [])


def _is_continuation(token: str) -> bool:
    return bool(_NUMBER.match(token)) or (":" in token and not token.startswith(":"))


def _lines(text: str) -> Iterator[str]:
    """The lines of ``text`` one at a time (LF, CRLF or CR), without building a list of them all."""
    start, end_of_text = 0, len(text)
    while start < end_of_text:
        end = text.find("\n", start)
        if end < 0:
            end = end_of_text
        line = text[start:end]
        start = end + 1
        if "\r" in line:
            pieces = line.split("\r")
            if not pieces[-1]:
                pieces.pop()
            yield from pieces
        else:
            yield line


#: A run of morph-delta lines (``d INDEX DX DY DZ``, no braces; LF or CRLF).
_DELTA_RUN = re.compile(r"(?:[ \t]*d[ \t][^\n{}]*\n){1,1024}")  # bounded: sre keeps state per repeat


def _numbered_lines_without_deltas(text: str) -> Iterator[tuple[int, str]]:
    """``(line number, line)`` for every line but the morph deltas; a run of deltas is skipped in one
    step in C (most of a CR2's lines are deltas: one Python step each would dominate reading it)."""
    number, position, end_of_text = 1, 0, len(text)
    while position < end_of_text:
        run = _DELTA_RUN.match(text, position)
        if run:
            number += text.count("\n", position, run.end())
            position = run.end()
            continue
        end = text.find("\n", position)
        if end < 0:
            end = end_of_text
        line = text[position:end]
        for k, piece in enumerate(line.split("\r") if "\r" in line else (line,)):
            if piece and not (piece.lstrip()[:2] in ("d ", "d\t") and "{" not in piece and "}" not in piece):
                yield number + k, piece
        number += 1
        position = end + 1


def parse(text: str, path: str | Path = "<text>", *, ignore: frozenset[str] = frozenset()) -> Node:
    """Parse Poser text into a tree; the returned node holds the file's top-level statements.

    Statements whose keyword is in ``ignore`` (without a block of their own) are
    dropped as they are read: a figure's morph deltas (``d INDEX DX DY DZ``, most of
    a CR2's lines) need not be kept to read its rig.

    Raises
    ------
    ReadError
        For unbalanced braces, naming the line of the stray ``}`` or of the
        block a truncated file leaves open.
    """
    from ..limits import limit

    root = Node(key="", args=[], line=0, children=[])
    stack = [root]
    budget = limit("statements")
    skip_d = "d" in ignore
    collecting = gc.isenabled()
    gc.disable()  # millions of small nodes: the cyclic collector would rescan them over and over
    try:
        if "\r" not in text or not _LONE_CR.search(text):
            # LF or CRLF: the lines by C splits, a slab at a time; a CRLF line's "\r" is whitespace to the tokens.
            for first, lines in _line_slabs(text):
                budget = _parse_lines(lines, stack, budget, skip_d, path, first)
        else:
            _parse_numbered(_numbered_lines_without_deltas(text) if skip_d else enumerate(_lines(text), 1),
                            stack, budget, skip_d, path)
    finally:
        if collecting:
            gc.enable()
    if len(stack) > 1:
        opened = stack[-1]
        what = "'" + " ".join([opened.key, *opened.args]) + "'" if opened.key else "'{'"
        raise ReadError(f"the file ends inside the block {what} opened at line {opened.line} "
                        f"(truncated file or unbalanced braces)", path=path, where=f"line {opened.line}")
    # Every anonymous top-level block, and any statement between them, as one block in file order.
    merged: list[Node] = []
    for node in root.children:
        if node.key == "" and node.children is not None:
            merged.extend(node.children)
        else:
            merged.append(node)
    root.children = merged
    return root


#: A CR line end not followed by LF (old Mac files): such text is read line by line in Python.
_LONE_CR = re.compile(r"\r(?!\n)")

#: Where a statement's first word makes it continue the previous statement: a number's first character.
_NUMBER_START = frozenset("0123456789+-.")


def _too_many(path: str | Path, number: int) -> ReadError:
    from ..limits import limit

    return ReadError(f"more than {limit('statements')} statements (set TOOLKIT_MAX_STATEMENTS to raise the limit)",
                     path=path, where=f"line {number}")


#: Characters of text split into lines at a time: a file of millions of short lines (a hostile one of 10 M
#: lines took 0.9 GB as one list of lines) is held as a few million characters' worth of line strings.
SLAB_CHARACTERS = 1 << 23


def _line_slabs(text: str) -> Iterator[tuple[int, list[str]]]:
    """``text.split("\n")`` in consecutive pieces of about :data:`SLAB_CHARACTERS` characters, cut at line
    ends, each with the number of its first line (from 1)."""
    size = max(1, SLAB_CHARACTERS)
    start, number = 0, 1
    while True:
        end = text.find("\n", start + size) if start + size < len(text) else -1
        lines = (text[start:] if end < 0 else text[start:end]).split("\n")
        yield number, lines
        if end < 0:
            return
        number += len(lines)
        start = end + 1


def _parse_lines(lines: list[str], stack: list[Node], budget: int, skip_d: bool, path: str | Path,
                 first: int = 1) -> int:
    """Parse ``lines`` (line ``first + k`` is ``lines[k]``) onto ``stack``, at most ``budget`` statements;
    returns the budget left.

    The hot loop of :func:`parse`, written for speed (a CR2 has tens of thousands of statements):
    the statement of a line without braces is made inline; lines with braces go through the tokens.
    """
    for number, line in enumerate(lines, first):
        if "{" not in line and "}" not in line:  # most lines: one statement or a continuation
            if skip_d and "d" in line and line.lstrip()[:2] in ("d ", "d\t"):
                continue
            words = line.split()
            if not words:
                continue
            key = words[0]
            budget -= 1 + len(words) // 64
            if budget < 0:
                raise _too_many(path, number)
            block = stack[-1].children
            if block and block[-1].children is None and (
                    (key[0] in _NUMBER_START and _NUMBER.match(key)) or (":" in key and key[0] != ":")):
                block[-1].args.extend(words)
            else:
                del words[0]
                block.append(Node(key, words, number))
            continue
        brace = line.strip()
        if brace == "{":  # a block of the statement before (most braces are alone on their line)
            block = stack[-1].children
            if block and block[-1].children is None:
                owner = block[-1]
            else:
                owner = Node("", [], number)
                block.append(owner)
            owner.children = []
            stack.append(owner)
        elif brace == "}" and len(stack) > 1:
            stack.pop()
        else:
            budget = _parse_braced(line, number, stack, budget, path)
    return budget


def _parse_numbered(lines: Iterable[tuple[int, str]], stack: list[Node], budget: int, skip_d: bool,
                    path: str | Path) -> None:
    """:func:`_parse_lines` for ``(line number, line)`` pairs (files with lone CR line ends)."""
    for number, line in lines:
        if "{" not in line and "}" not in line:
            if skip_d and line.lstrip()[:2] in ("d ", "d\t"):
                continue
            words = line.split()
            if words:
                budget = _statement(words, number, stack, budget, path)
            continue
        budget = _parse_braced(line, number, stack, budget, path)


def _statement(words: list[str], number: int, stack: list[Node], budget: int, path: str | Path) -> int:
    """Add the statement ``words`` (of line ``number``) to the open block; returns the budget left."""
    budget -= 1 + len(words) // 64
    if budget < 0:
        raise _too_many(path, number)
    block = stack[-1].children
    if block and _is_continuation(words[0]) and block[-1].children is None:
        block[-1].args.extend(words)
    else:
        block.append(Node(key=words[0], args=words[1:], line=number))
    return budget


def _parse_braced(line: str, number: int, stack: list[Node], budget: int, path: str | Path) -> int:
    """One line with braces: its statements, blocks opened and closed; returns the budget left."""
    words: list[str] = []
    for token in _TOKEN.findall(line):
        if token == "{":
            if words:
                budget = _statement(words, number, stack, budget, path)
                words = []
            block = stack[-1].children
            if block and block[-1].children is None:
                owner = block[-1]
            else:
                owner = Node(key="", args=[], line=number)
                block.append(owner)
            owner.children = []
            stack.append(owner)
        elif token == "}":
            if words:
                budget = _statement(words, number, stack, budget, path)
                words = []
            if len(stack) == 1:
                raise ReadError("unbalanced '}': no block is open here", path=path, where=f"line {number}")
            stack.pop()
        else:
            words.append(token)
    if words:
        budget = _statement(words, number, stack, budget, path)
    return budget


def read_text(path: str | Path, *, max_bytes: int | None = None) -> str:
    """The text of a Poser file, gunzipped when it is compressed (by magic number, not extension).

    Raises
    ------
    ReadError
        When the file cannot be read, or decompresses past ``max_bytes`` (a gzip bomb).
    """
    path = Path(path)
    if max_bytes is None:
        from ..limits import limit

        max_bytes = limit("decompressed_bytes")
    try:
        with open(path, "rb") as handle:
            head = handle.read(2)
            handle.seek(0)
            if head == b"\x1f\x8b":
                import gzip  # .crz, .pzz, ...

                data = bytearray()
                try:
                    with gzip.GzipFile(fileobj=handle) as stream:
                        while chunk := stream.read(1 << 20):
                            data.extend(chunk)
                            if len(data) > max_bytes:
                                raise ReadError(f"decompresses to more than {max_bytes} bytes; refusing "
                                                f"(gzip bomb?)", path=path)
                except (OSError, EOFError, zlib.error) as exc:
                    raise ReadError(f"corrupt gzip data: {exc}", path=path) from exc
                raw = bytes(data)
            else:
                if os.fstat(handle.fileno()).st_size > max_bytes:
                    raise ReadError(f"file is larger than {max_bytes} bytes", path=path)
                raw = handle.read()
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    return raw.decode("latin-1")


def numbers(node: Node, count: int, path: str | Path, what: str | None = None) -> list[float]:
    """The first ``count`` arguments of ``node`` as floats, or a ReadError naming the line."""
    try:
        values = [float(a) for a in node.args[:count]]
    except ValueError:
        raise ReadError(f"{what or node.key} needs {count} numbers, got {' '.join(node.args[:count])!r}",
                        path=path, where=f"line {node.line}") from None
    if len(values) < count:
        raise ReadError(f"{what or node.key} needs {count} numbers, got {len(values)}", path=path,
                        where=f"line {node.line}")
    return values
