"""Shared fixtures. Corpus data is read in place from ../shared/corpus, never copied."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT.parent / "shared" / "corpus"


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The shared corpus folder; tests using it skip when it is absent."""
    if not CORPUS.is_dir():
        pytest.skip(f"shared corpus not found at {CORPUS} (it lives beside the repository)")
    return CORPUS


@pytest.fixture
def zmq_context() -> Iterator[Any]:
    """A ZeroMQ context destroyed (every socket closed, linger 0) however the test ends: a
    context left to the garbage collector blocks its finalizer in zmq_ctx_term while any
    of its sockets is open, and pytest hangs there instead of reporting the failure."""
    import zmq

    context = zmq.Context()
    yield context
    context.destroy(linger=0)
