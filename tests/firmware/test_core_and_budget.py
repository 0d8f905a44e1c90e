"""The portable C core's host unit tests (ASan/UBSan, the shared vector file) and the
firmware's flash/RAM budgets, run through the firmware Makefile."""

from __future__ import annotations

import re


def test_core_unit_tests_pass_with_sanitizers_against_the_vector_file(make_firmware):
    r = make_firmware("unit")
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(
        r"vectors: (\d+) frame lines encoded and decoded, (\d+) corrupt lines "
        r"rejected",
        r.stdout,
    )
    assert m, r.stdout
    assert int(m.group(1)) >= 10 and int(m.group(2)) >= 6
    assert re.search(r"core tests: \d+ checks, 0 failures", r.stdout), r.stdout


def test_firmware_builds_within_flash_and_ram_budgets(firmware_build, make_firmware):
    r = make_firmware("size")
    assert r.returncode == 0, r.stdout + r.stderr
    m = re.search(r"budget: flash (\d+) / (\d+) bytes .*static RAM (\d+) / (\d+) bytes", r.stdout)
    assert m, r.stdout
    flash, flash_max, ram, ram_max = map(int, m.groups())
    assert flash_max == 16384 and ram_max == 1024
    assert 1000 < flash <= flash_max and 0 < ram <= ram_max


def test_budget_check_fails_the_build_when_exceeded(firmware_build, make_firmware):
    # The same ELF against a budget it cannot meet: the check must fail, not just print.
    r = make_firmware("size", "FLASH_BUDGET=1024", "RAM_BUDGET=64")
    assert r.returncode != 0
    assert "FLASH BUDGET EXCEEDED" in r.stderr and "RAM BUDGET EXCEEDED" in r.stderr
