"""Pausing Python's cyclic garbage collector while a reader builds many small objects."""
from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def paused_gc() -> Iterator[None]:
    """No cyclic collection inside the block; the collector's previous state afterwards.

    A reader that makes tens of thousands of short-lived containers (a CR2's statement tree,
    an OBJ's rows) would otherwise have them scanned by every collection that runs while they
    live: on PHF the tree alone was walked three times (a young, a middle and a full
    collection, 0.04-0.05 s of a 0.6 s conversion). They are freed by reference counting
    before the block ends; cycles made inside it are collected later, nothing leaks.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
