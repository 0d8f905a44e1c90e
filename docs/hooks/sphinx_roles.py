"""MkDocs hook: render the Sphinx roles left in docstrings as plain code.

Docstrings say ``:func:`normalize``` or ``:class:`~gimbalkit.devices.sink.JointSink```
(numpydoc style). mkdocstrings renders the backquoted part as code and leaves the role in
front of it as text; this drops the role, and for a ``~`` target keeps only the last name,
as Sphinx does.
"""

from __future__ import annotations

import re

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|mod|data|exc|obj|const):<code>(~?)([^<]*)</code>")


def _plain(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    return f"<code>{target.rsplit('.', 1)[-1] if tilde else target}</code>"


def on_page_content(html: str, **kwargs: object) -> str:
    """Replace every ``:role:<code>target</code>`` in a rendered page."""
    return _ROLE.sub(_plain, html)
