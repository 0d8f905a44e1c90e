"""Flake hunt: the timing-sensitive suites run N times in a row, failures counted per test.

A suite that passes once proves little about a suite that never flakes. This runs the
suites whose tests touch real time (simulated boards on ptys, twins on threads or in child
processes, the firmware in simavr, the control loop and the demo) ``--runs`` times, each
run one ``pytest`` process, optionally with a CPU burner on every core (``--burn``: one
busy-looping process per core at normal priority, the load of a CI machine running other
jobs), and reports every test that failed or errored in any run.

Each run writes a JUnit XML report; the script reads the outcome of every test from it
and prints a table (test, failures, runs) plus the load average before and after each
run, then writes ``benchmarks/results/flake_hunt.json``. Exit status 1 if any test
failed in any run.

``CI=true`` is set in the runs' environment, as CI sets it (hypothesis then draws its
examples derandomised). Add ``--slow`` to include the tests marked ``slow``.

Usage (from the repository root)::

    .venv/bin/python benchmarks/flake_hunt.py --runs 10 --burn
    .venv/bin/python benchmarks/flake_hunt.py --runs 3 tests/io_dynamixel
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

#: The suites whose tests run against real time (the issue's list).
SUITES = (
    "tests/firmware",
    "tests/io_dynamixel",
    "tests/io_serial",
    "tests/control/test_loop.py",
    "tests/control/test_demo.py",
    "tests/sim",
)


def outcomes(junit_xml: Path) -> dict[str, str]:
    """Outcome of every test case in a JUnit XML report.

    Parameters
    ----------
    junit_xml : Path
        A report written by ``pytest --junitxml``.

    Returns
    -------
    dict
        ``{test id: "passed" | "failed" | "error" | "skipped"}``, the test id as
        ``classname::name`` (pytest's dotted module path and the test's name).
    """
    out: dict[str, str] = {}
    root = ET.parse(junit_xml).getroot()
    for case in root.iter("testcase"):
        name = f"{case.get('classname', '')}::{case.get('name', '')}"
        kinds = {child.tag for child in case}
        if "failure" in kinds:
            out[name] = "failed"
        elif "error" in kinds:
            out[name] = "error" if out.get(name) != "failed" else "failed"
        elif "skipped" in kinds:
            out.setdefault(name, "skipped")
        else:
            out.setdefault(name, "passed")
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the flake hunt; see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("suites", nargs="*", help=f"test paths (default: {' '.join(SUITES)})")
    ap.add_argument("--runs", type=int, default=10, help="runs in a row (default 10)")
    ap.add_argument("--burn", action="store_true", help="a busy-looping process per core meanwhile")
    ap.add_argument("--slow", action="store_true", help="include the tests marked slow")
    ap.add_argument("--out", default=str(RESULTS / "flake_hunt.json"), help="JSON report path")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    suites = args.suites or list(SUITES)

    burners: list[subprocess.Popen] = []
    if args.burn:
        for _ in range(os.cpu_count() or 1):  # each spins until terminated
            burners.append(subprocess.Popen([sys.executable, "-c", "while True: pass"]))
    env = {**os.environ, "CI": "true"}
    runs: list[dict] = []
    per_test: dict[str, dict[str, int]] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="gimbalkit-flake-hunt-") as tmp:
            for k in range(1, args.runs + 1):
                report = Path(tmp) / f"run{k}.xml"
                cmd = [sys.executable, "-m", "pytest", *suites, "-q", "-p", "no:cacheprovider"]
                cmd += [f"--junitxml={report}", "-o", "junit_family=xunit1"]
                if args.slow:
                    cmd += ["-m", "slow or not slow"]
                load0 = os.getloadavg()
                t0 = time.monotonic()
                proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
                wall = time.monotonic() - t0
                load1 = os.getloadavg()
                if not report.exists():
                    sys.stderr.write(proc.stdout[-4000:] + proc.stderr[-4000:])
                    raise SystemExit(f"flake_hunt: run {k} wrote no report (exit {proc.returncode})")
                result = outcomes(report)
                bad = sorted(t for t, o in result.items() if o in ("failed", "error"))
                for test, outcome in result.items():
                    row = per_test.setdefault(test, {"runs": 0, "failures": 0, "skipped": 0})
                    row["runs"] += 1
                    row["failures"] += outcome in ("failed", "error")
                    row["skipped"] += outcome == "skipped"
                runs.append(
                    {
                        "run": k,
                        "exit": proc.returncode,
                        "tests": len(result),
                        "failed": bad,
                        "wall_s": round(wall, 1),
                        "loadavg_before": [round(x, 2) for x in load0],
                        "loadavg_after": [round(x, 2) for x in load1],
                    }
                )
                print(
                    f"run {k:2d}/{args.runs}: {len(result)} tests, {len(bad)} failed, "
                    f"{wall:6.1f} s, load {load0[0]:.2f} -> {load1[0]:.2f}"
                    + (f"  {', '.join(bad)}" if bad else ""),
                    flush=True,
                )
                if bad:  # the failure's text, for the report
                    tail = (
                        proc.stdout[proc.stdout.find("= FAILURES =") :]
                        if "= FAILURES =" in proc.stdout
                        else ""
                    )
                    runs[-1]["output_tail"] = tail[:40000]
    finally:
        for b in burners:
            b.terminate()
        for b in burners:
            b.wait(timeout=30)

    flaky = {t: r for t, r in per_test.items() if r["failures"]}
    print()
    print(f"{'test':90s} {'failed':>6s} {'runs':>5s}")
    for test, r in sorted(flaky.items(), key=lambda kv: -kv[1]["failures"]):
        print(f"{test[:90]:90s} {r['failures']:6d} {r['runs']:5d}")
    total_fail = sum(r["failures"] for r in per_test.values())
    print(
        f"{len(per_test)} tests x {args.runs} runs: {total_fail} failures in {len(flaky)} tests "
        f"(burner: {'on ' + str(len(burners)) + ' cores' if burners else 'off'}); CPU: {machine.cpu()}"
    )
    result = {
        "suites": suites,
        "runs": args.runs,
        "burn_processes": len(burners),
        "slow": args.slow,
        "cpu": machine.cpu(),
        "cores": os.cpu_count(),
        "tests": len(per_test),
        "failures": total_fail,
        "flaky": flaky,
        "per_run": runs,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    print(f"written {out}")
    return 1 if total_fail else 0


if __name__ == "__main__":
    sys.exit(main())
