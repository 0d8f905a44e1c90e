"""The README's fake-SMBus example runs as printed."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_fake_smbus_example_in_readme_runs():
    text = README.read_text(encoding="utf-8")
    section = text.split("### Test your code against a fake SMBus", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[1] == "[(107, 128), (107, 1)] []"
    assert lines[2].startswith("123 1498.7")
    assert "PRE_SCALE write 50 while awake" in lines[3]
