"""The package's layout (tools/layout.py): short modules, no import cycle, no private name
imported across modules -- checked on viip itself and, so the checker can fail, on small
packages made to break each rule."""

import subprocess
import sys
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import layout  # noqa: E402


def test_viip_keeps_its_layout():
    problems, sizes = layout.report(ROOT / "src" / "viip", 400)
    assert problems == []
    assert len(sizes) > 40  # it saw the whole package


def _package(tmp_path, files: dict) -> Path:
    pkg = tmp_path / "pkg"
    for name, text in files.items():
        p = pkg / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return pkg


def test_finds_a_cycle_through_a_lazy_import(tmp_path):
    pkg = _package(tmp_path, {"__init__.py": "", "a.py": "from .b import f\n",
                              "b.py": "def f():\n    from .a import g\n    return g\n"})
    problems, _ = layout.report(pkg, 400)
    assert problems == ["import cycle: pkg.a <-> pkg.b"]


def test_finds_a_private_name_and_a_long_module(tmp_path):
    long = '"""doc"""\n' + "\n".join(f"x{i} = {i}  # a comment" for i in range(5)) + "\n\n# only a comment\n"
    pkg = _package(tmp_path, {"__init__.py": "", "a.py": "from .b import _hidden\n", "b.py": "_hidden = 1\n",
                              "c.py": long})
    problems, sizes = layout.report(pkg, 4)
    assert sizes["pkg.c"] == 5  # the docstring, the comment line and blank lines do not count
    assert "pkg.a: imports the private name _hidden from pkg.b" in problems
    assert "pkg.c: 5 lines of code (> 4)" in problems


def test_the_script_exits_1_on_a_problem(tmp_path):
    pkg = _package(tmp_path, {"__init__.py": "", "a.py": "import pkg.b\n", "b.py": "import pkg.a\n"})
    r = subprocess.run([sys.executable, str(ROOT / "tools" / "layout.py"), str(pkg)], capture_output=True, text=True)
    assert r.returncode == 1 and "import cycle" in r.stdout
