"""The README stays a first-ten-minutes page, and no relative link in it or the docs is dead.

Relative links are resolved as GitHub resolves them: from the folder of the file that
holds them. A ``#fragment`` is ignored here (``make docs`` checks anchors inside the site).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").rglob("*.md"))

#: Markdown inline links and images, ``[text](target)`` / ``![alt](target "title")``.
_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
_CODE_SPAN = re.compile(r"`[^`\n]*`")


def relative_links(text: str) -> list[str]:
    """Link targets in markdown ``text`` that are paths in the repository (not URLs or anchors)."""
    text = _CODE_SPAN.sub("", _FENCE.sub("", text))
    targets = []
    for target in _LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith(("#", "/")):
            continue  # a URL, mailto:, an anchor in the same page, or a site-absolute path
        targets.append(target.split("#", 1)[0])
    return targets


def test_readme_is_at_most_300_lines():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines; move detail into docs/"


def test_link_parser_finds_relative_targets_only():
    text = (
        '[a](docs/x.md) [b](docs/y.md#part) ![c](img.png "t") [d](https://example.org)'
        " [e](#here) `[f](not/a/link.md)`\n```\n[g](in/a/fence.md)\n```\n"
    )
    assert relative_links(text) == ["docs/x.md", "docs/y.md", "img.png"]


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: str(p.relative_to(REPO)))
def test_relative_links_point_at_existing_files(page: Path):
    missing = [t for t in relative_links(page.read_text(encoding="utf-8")) if not (page.parent / t).exists()]
    assert not missing, f"{page.relative_to(REPO)} links to missing files: {missing}"


def test_readme_links_into_the_docs():
    targets = relative_links(README.read_text(encoding="utf-8"))
    assert any(t.startswith("docs/") for t in targets)
