"""The package's layout in numbers: code lines per module and the import graph.

    python tools/layout.py [--max-lines 400] [SRC]     (SRC defaults to src/viip)

Counts the lines of code of every module (docstrings, comments and blank lines aside),
builds the graph of imports between viip's modules -- every import statement, also the
lazy ones inside functions -- and reports:

* modules over ``--max-lines`` lines of code;
* import cycles (strongly connected components of more than one module) among the
  explicit imports (the implicit import of a parent package is not counted);
* private names (``_name``) imported from another viip module.

Exit code 0 when none is found, 1 otherwise (2 for bad usage).
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path


def code_lines(source: str) -> int:
    """Lines that hold code: not blank, not only a comment, not part of a docstring."""
    tree = ast.parse(source)
    doc: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            first = body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                doc.update(range(first.lineno, first.end_lineno + 1))
    return sum(1 for i, line in enumerate(source.splitlines(), 1)
               if line.strip() and not line.strip().startswith("#") and i not in doc)


def module_name(path: Path, src: Path) -> str:
    rel = path.relative_to(src.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(mod: str, is_pkg: bool, level: int, target: str | None) -> str:
    """The absolute name of ``from <level dots><target> import ...`` inside ``mod``."""
    if level == 0:
        return target or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join(base + ([target] if target else []))


def imports(path: Path, mod: str, modules: set[str], src: Path) -> list[tuple[str, str | None]]:
    """(imported viip module, imported name or None) for every import in the file; the
    import of a compiled extension module is left out."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == mod.split(".")[0]:
                    out.append((_longest(a.name, modules), None))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(mod, is_pkg, node.level, node.module)
            if target.split(".")[0] != mod.split(".")[0]:
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in modules:  # `from pkg import submodule`
                    out.append((sub, None))
                elif _compiled(src, target, a.name):
                    continue
                else:
                    out.append((_longest(target, modules), a.name))
    return out


def _longest(name: str, modules: set[str]) -> str:
    parts = name.split(".")
    while parts and ".".join(parts) not in modules:
        parts.pop()
    return ".".join(parts)


def _compiled(src: Path, package: str, name: str) -> bool:
    """``name`` is a compiled extension module of ``package`` (its C++ source is beside it)."""
    folder = src.parent.joinpath(*package.split("."))
    return (folder / f"{name}.cpp").is_file()


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with a cycle (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def report(src: Path, max_lines: int) -> tuple[list[str], dict[str, int]]:
    """(problems, code lines per module)."""
    files = sorted(src.rglob("*.py"))
    mods = {module_name(p, src): p for p in files}
    names = set(mods)
    sizes = {m: code_lines(p.read_text()) for m, p in mods.items()}
    problems = [f"{m}: {n} lines of code (> {max_lines})" for m, n in sorted(sizes.items()) if n > max_lines]
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        for target, name in imports(p, m, names, src):
            if not target or target == m and name is None:
                continue
            # a package's __init__ importing its own submodules is not an edge back to it
            if target != m:
                graph[m].add(target)
            if name and name.startswith("_") and not name.startswith("__") and target != m:
                problems.append(f"{m}: imports the private name {name} from {target}")
    for comp in cycles(graph):
        problems.append("import cycle: " + " <-> ".join(comp))
    return problems, sizes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src", nargs="?", default=str(Path(__file__).resolve().parents[1] / "src" / "viip"))
    p.add_argument("--max-lines", type=int, default=400)
    p.add_argument("--sizes", action="store_true", help="also print every module's size")
    a = p.parse_args(argv)
    src = Path(a.src)
    if not (src / "__init__.py").is_file():
        print(f"layout: {src} is not a package folder", file=sys.stderr)
        return 2
    problems, sizes = report(src, a.max_lines)
    if a.sizes:
        for m, n in sorted(sizes.items(), key=lambda kv: -kv[1]):
            print(f"{n:5d}  {m}")
    for line in problems:
        print(line)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
