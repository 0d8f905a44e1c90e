"""The house rules of the code base, checked on the source: no import cycle among
gimbalkit's modules, no module importing another's private names, the library never
importing gimbalsim (only the demo command may), no run-time source inspection, one error
base for every exception class, and no writes to stderr from the library (it logs)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
SIM = Path(__file__).resolve().parents[1] / "sim"


def modules(root: Path, package: str) -> dict[str, Path]:
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


LIB = modules(SRC, "gimbalkit")
SIMS = modules(SIM, "gimbalsim")


def imports(name: str, path: Path):
    """(module imported, names imported from it, line, at module level?) of every import."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    top = set(id(n) for n in tree.body)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, [], node.lineno, id(node) in top
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")
                parent = parent[: len(parent) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            yield base, [a.name for a in node.names], node.lineno, id(node) in top


def resolve(target: str, names: list[str], known: dict[str, Path]) -> list[str]:
    """The modules an import makes Python load (a `from pkg import mod` loads pkg.mod)."""
    out = [target] if target in known else []
    out += [f"{target}.{n}" for n in names if f"{target}.{n}" in known]
    return out


def test_no_import_cycle_among_module_level_imports():
    graph = {m: set() for m in LIB}
    for name, path in LIB.items():
        for target, names, _, top in imports(name, path):
            if top:  # function-level imports are deliberate lazy edges
                graph[name].update(t for t in resolve(target, names, LIB) if t != name)
    # A package's own __init__ importing its submodules is the public face, not a cycle.
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(m, stack):
        state[m] = 1
        for t in sorted(graph[m]):
            if m.startswith(t + ".") or t.startswith(m + "."):
                continue
            if state.get(t) == 1:
                cycle.extend(stack[stack.index(t) :] + [t] if t in stack else [m, t])
                return True
            if state.get(t) is None and visit(t, stack + [t]):
                return True
        state[m] = 2
        return False

    for m in sorted(graph):
        if state.get(m) is None and visit(m, [m]):
            break
    assert not cycle, " -> ".join(cycle)


@pytest.mark.parametrize("tree", [LIB, SIMS], ids=["gimbalkit", "gimbalsim"])
def test_no_module_imports_private_names_of_another(tree):
    bad = []
    for name, path in tree.items():
        for target, names, line, _ in imports(name, path):
            own_package = (
                name.split(".")[:2] == target.split(".")[:2] and target.split(".")[0] == name.split(".")[0]
            )
            for n in names:
                # A package may use its own private modules (quat._array, ...); nobody may
                # reach into another module's underscore names. The compiled core has one
                # loader, gimbalkit.backend.
                if n.startswith("_") and not n.startswith("__"):
                    is_module = f"{target}.{n}" in LIB or f"{target}.{n}" in SIMS
                    if not (is_module and own_package) and not (
                        name == "gimbalkit.backend" and n == "_ccore"
                    ):
                        bad.append(f"{path.relative_to(path.parents[2])}:{line}: from {target} import {n}")
            if any(p.startswith("_") and not p.startswith("__") for p in target.split(".")[1:]):
                if not (own_package and target.split(".")[:2] == name.split(".")[:2]):
                    bad.append(f"{path.relative_to(path.parents[2])}:{line}: import {target}")
    assert not bad, "\n".join(bad)


#: The CLI commands that run the simulator: the demo, and tune (it measures the simulated
#: servos' response).
SIM_COMMANDS = ("gimbalkit.commands.demo", "gimbalkit.commands.tune")


def test_the_library_never_imports_gimbalsim_but_in_the_demo_and_tune_commands():
    bad = [
        f"{p}:{line}"
        for name, p in LIB.items()
        for target, _, line, _ in imports(name, p)
        if target.split(".")[0] == "gimbalsim" and name not in SIM_COMMANDS
    ]
    assert not bad, bad


def test_no_runtime_source_inspection():
    bad = [str(p) for p in LIB.values() if "getsource" in p.read_text(encoding="utf-8")]
    assert not bad, bad


def test_every_exception_class_derives_from_gimbalkit_error():
    import importlib

    from gimbalkit.errors import GimbalkitError

    bad = []
    for name, path in LIB.items():
        if name.endswith("__main__"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        classes = [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
        if not classes:
            continue
        module = importlib.import_module(name)
        for cls_name in classes:
            cls = getattr(module, cls_name)
            if isinstance(cls, type) and issubclass(cls, BaseException) and not issubclass(cls, Warning):
                if not issubclass(cls, GimbalkitError):
                    bad.append(f"{name}.{cls_name}")
    assert not bad, bad


def test_the_library_writes_nothing_to_stderr_itself_outside_the_cli():
    """Library modules log through `logging`; only the command-line front end prints."""
    bad = []
    for name, path in LIB.items():
        if name.startswith(("gimbalkit.commands", "gimbalkit.cli")) or name == "gimbalkit.__main__":
            continue
        text = path.read_text(encoding="utf-8")
        if "sys.stderr.write" in text or "file=sys.stderr" in text:
            bad.append(name)
    assert not bad, bad
