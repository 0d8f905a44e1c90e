"""Subcommands of the ``gimbalkit`` command line, one module each (see :mod:`gimbalkit.cli`)."""
