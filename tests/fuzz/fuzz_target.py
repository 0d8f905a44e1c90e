"""What every harness shares: run a reader on fuzzer bytes, accept only clean outcomes."""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable

import atheris

with atheris.instrument_imports():
    from gimbalkit.errors import GimbalkitError


def file_target(suffix: str, reader: Callable[[str], object]) -> Callable[[bytes], None]:
    """A fuzz target writing each input to one temporary ``*suffix`` file for ``reader``."""
    fd, path = tempfile.mkstemp(suffix=suffix)
    os.close(fd)

    def target(data: bytes) -> None:
        with open(path, "wb") as fh:
            fh.write(data)
        try:
            reader(path)
        except GimbalkitError:
            pass

    return target


def main(target: Callable[[bytes], None]) -> None:
    """Run ``target`` under atheris with the command line's libFuzzer options."""
    import warnings

    warnings.simplefilter("ignore")  # readers warn about what they recover from
    atheris.Setup(sys.argv, target)
    atheris.Fuzz()
