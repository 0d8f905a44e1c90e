"""``python -m gimbalkit`` runs the command-line interface."""

from gimbalkit.cli import main

raise SystemExit(main())
