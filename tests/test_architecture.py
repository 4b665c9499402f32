"""The house rules of the architecture, enforced by reading the sources (``ast``, ``tokenize``).

* **Layers** (docs/architecture.md): the subpackages and top-level modules of ``usm_qp``
  import one way, each from its own layer or the ones below it (:data:`LAYERS`), and no
  two of them import each other, directly or around a loop. Every import counts: at
  module level, inside functions (lazy imports) and under ``TYPE_CHECKING``; an
  exception is listed in :data:`EXEMPT` with its reason.
* **Size**: no file of ``usm_qp/`` over 400 lines; no function over 60 lines, except the
  compiled kernels (functions decorated with the project's numba wrapper,
  ``usm_qp.jit.jit``), whose loops are written out on purpose.
* **The repository stands alone**: no code, test, doc, example or benchmark cites a
  document that is not in it (design notes outside the checkout, numbered tracker
  threads); it cites the thesis and its own files.

Each check is a function of source text, so the last test runs them on synthetic
sources and proves that each one catches what it forbids.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "usm_qp"

LAYERS: tuple[tuple[str, ...], ...] = (  # lowest first
    ("usm_qp.errors", "usm_qp.checks", "usm_qp.params", "usm_qp.paths", "usm_qp.jit"),
    ("usm_qp.kinematics",),
    ("usm_qp.collision",),
    ("usm_qp.tasks",),
    ("usm_qp.stack",),
    ("usm_qp.solvers",),  # the QP back-ends by name, for resolutions and allocation
    ("usm_qp.resolutions",),
    ("usm_qp.guidance",),
    ("usm_qp.control",),
    ("usm_qp",),  # the package namespace: re-exports the IK core and the allocator
    ("usm_qp.simulation",),
    ("usm_qp.scenarios",),
    ("usm_qp.reports",),  # viewer, video, replay of results folders
    ("usm_qp.bench", "usm_qp.model_report"),
    ("usm_qp.cli", "usm_qp.data"),  # the command line; the robot and scene generators
)
EXEMPT: dict[tuple[str, str], str] = {}  # (importer, imported) -> why it may go upwards

MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 60
JIT = ("usm_qp.jit", "jit")  # the decorator of the compiled kernels
TEXT_SUFFIXES = {".py", ".md", ".toml", ".ipynb", ".txt", ".json", ".xml", ".yml", ".yaml",
                 ".cfg", ".sh", ".csv"}
SCANNED = ("usm_qp", "tests", "docs", "examples", "benchmarks", "README.md",
           "pyproject.toml")
# Citations of documents outside the repository. Written so that this file does not
# match itself ([P], [T], [h]); a variable named in code (``SPEC = ...``) is not prose:
# in Python only comments and strings are read, elsewhere an assignment is skipped.
EXTERNAL = [re.compile(p) for p in (
    r"\bS[P]EC\b(?!\s*=[^=])",  # the system's design notes
    r"\bS[T]YLE\b(?!\s*=[^=])",  # the house style notes
    r"(?i)\bs[p]ec\.md\b|\bs[t]yle\.md\b",
    r"(?i)\bissues?\s*#?\s*\d+",  # a tracker thread by number
    r"\.\./s[h]ared\b|/work/s[h]ared\b",  # the folder beside the checkout
)]


# -- sources -------------------------------------------------------------------------
def package_sources(package: Path = PACKAGE) -> dict[str, tuple[str, bool]]:
    """Module name -> (source text, whether it is a package's ``__init__``)."""
    sources = {}
    for path in sorted(package.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        init = parts[-1] == "__init__"
        sources[".".join(parts[:-1] if init else parts)] = (path.read_text(), init)
    return sources


def _imported(node: ast.AST, module: str, init: bool, known: set[str]) -> list[str]:
    """The modules an import statement names (``from a import b`` names ``a.b`` when
    that is a module, else ``a``; relative imports resolved)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    base = node.module or ""
    if node.level:
        package = module.split(".") if init else module.split(".")[:-1]
        package = package[:len(package) - node.level + 1]
        base = ".".join(package + ([base] if base else []))
    return [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]


def node_of(module: str) -> str:
    """The architecture's unit a module belongs to: ``usm_qp.<subpackage or module>``,
    or ``usm_qp`` for the package's own ``__init__``."""
    return ".".join(module.split(".")[:2])


def dependencies(sources: Mapping[str, tuple[str, bool]]) -> dict[tuple[str, str], list[str]]:
    """(importer unit, imported unit) -> where (``module:line``), for units that differ."""
    known = set(sources)
    edges: dict[tuple[str, str], list[str]] = {}
    for module, (text, init) in sources.items():
        for node in ast.walk(ast.parse(text)):
            for target in _imported(node, module, init, known):
                if target.split(".")[0] != "usm_qp":
                    continue
                a, b = node_of(module), node_of(target)
                line = f"{module}:{node.lineno}"
                if a != b and line not in edges.setdefault((a, b), []):
                    edges[a, b].append(line)
    return edges


def find_cycle(edges: Iterable[tuple[str, str]]) -> list[str] | None:
    """One import loop (its units, the first repeated at the end), or None."""
    graph: dict[str, set[str]] = {}
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state and (loop := visit(m)) is not None:
                return loop
        path.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (loop := visit(n)) is not None:
            return loop
    return None


def layer_violations(edges: Mapping[tuple[str, str], list[str]],
                     layers=LAYERS, exempt=EXEMPT) -> list[str]:
    """Imports of a unit from a higher layer, and units that are in no layer."""
    rank = {unit: i for i, layer in enumerate(layers) for unit in layer}
    out = []
    for (a, b), where in sorted(edges.items()):
        missing = [u for u in (a, b) if u not in rank]
        if missing:
            out.append(f"{', '.join(missing)} is in no layer (add it to LAYERS)")
        elif rank[b] > rank[a] and (a, b) not in exempt:
            out.append(f"{a} imports {b}, a higher layer, at {', '.join(where)}")
    return out


# -- sizes ---------------------------------------------------------------------------
def _jit_names(tree: ast.Module) -> set[str]:
    """The names this module binds to the project's kernel decorator."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == JIT[0]:
            names |= {a.asname or a.name for a in node.names if a.name == JIT[1]}
    return names


def _is_kernel(func: ast.FunctionDef | ast.AsyncFunctionDef, jit_names: set[str]) -> bool:
    for d in func.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        if isinstance(d, ast.Name) and d.id in jit_names:
            return True
        if isinstance(d, ast.Attribute) and ast.unparse(d) in (".".join(JIT), "jit.jit"):
            return True
    return False


def long_functions(text: str, limit: int = MAX_FUNCTION_LINES) -> list[tuple[str, int, int]]:
    """(name, first line, length) of each function longer than ``limit`` lines (its
    decorators excluded, its docstring included) that is not a compiled kernel."""
    tree = ast.parse(text)
    jit_names = _jit_names(tree)
    return [(f.name, f.lineno, f.end_lineno - f.lineno + 1) for f in ast.walk(tree)
            if isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef)
            and f.end_lineno - f.lineno + 1 > limit and not _is_kernel(f, jit_names)]


# -- external references -------------------------------------------------------------
def _prose(text: str, python: bool) -> Iterable[tuple[int, str]]:
    """(line number, text) of what a reader reads as prose: in Python its comments and
    strings, elsewhere every line."""
    if not python:
        yield from enumerate(text.splitlines(), 1)
        return
    kinds = {tokenize.COMMENT, tokenize.STRING, getattr(tokenize, "FSTRING_MIDDLE", -1)}
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type in kinds:
                for i, line in enumerate(tok.string.splitlines()):
                    yield tok.start[0] + i, line
    except (tokenize.TokenError, SyntaxError):
        yield from enumerate(text.splitlines(), 1)


def external_references(text: str, python: bool) -> list[tuple[int, str]]:
    """(line number, line) of each citation of a document outside the repository."""
    return [(n, line.strip()) for n, line in _prose(text, python)
            if any(p.search(line) for p in EXTERNAL)]


def scanned_files(root: Path = ROOT) -> list[Path]:
    """The repository's text files that a reader of the repository reads."""
    files = []
    for name in SCANNED:
        path = root / name
        candidates = [path] if path.is_file() else sorted(path.rglob("*"))
        files += [f for f in candidates if f.is_file() and f.suffix in TEXT_SUFFIXES
                  and "__pycache__" not in f.parts]
    return files


# -- the tests -----------------------------------------------------------------------
def test_no_import_cycle_between_subpackages():
    edges = dependencies(package_sources())
    loop = find_cycle(edges)
    assert loop is None, "import loop " + " -> ".join(loop) + ": " + "; ".join(
        f"{a} -> {b} at {', '.join(edges[a, b])}" for a, b in zip(loop[:-1], loop[1:], strict=True))


def test_imports_follow_the_layers():
    edges = dependencies(package_sources())
    assert edges  # the graph was read (a broken parse would pass vacuously)
    assert layer_violations(edges) == []
    unused = set(EXEMPT) - set(edges)
    assert not unused, f"exemptions for imports that no longer exist: {sorted(unused)}"


def test_every_unit_of_the_package_is_in_a_layer():
    units = {node_of(m) for m in package_sources()}
    layered = {u for layer in LAYERS for u in layer}
    assert units - layered == set(), "add the new units to LAYERS"
    assert layered - units == set(), "LAYERS names units that no longer exist"


def test_no_file_over_400_lines():
    long = {m: text.count("\n") + (not text.endswith("\n"))
            for m, (text, _) in package_sources().items()}
    assert {m: n for m, n in long.items() if n > MAX_FILE_LINES} == {}


def test_no_function_over_60_lines_outside_compiled_kernels():
    found = {f"{m}:{line} {name}": n for m, (text, _) in package_sources().items()
             for name, line, n in long_functions(text)}
    assert found == {}


def test_no_reference_to_documents_outside_the_repository():
    files = scanned_files()
    assert len(files) > 100 and ROOT / "README.md" in files
    found = [f"{f.relative_to(ROOT)}:{n}: {line[:100]}" for f in files
             for n, line in external_references(f.read_text(errors="replace"),
                                                f.suffix == ".py")]
    assert found == []


def test_the_checks_catch_what_they_forbid():
    """Each check on synthetic sources: what it must catch, and what it must let be."""
    # a loop through a lazy import inside a function, and an import across the layers
    loop = {"usm_qp.alpha.x": ("from usm_qp.beta import y\n", False),
            "usm_qp.beta": ("", True),
            "usm_qp.beta.y": ("def f():\n    import usm_qp.alpha.x\n", False),
            "usm_qp.alpha": ("from . import x\n", True)}
    edges = dependencies(loop)
    assert set(edges) == {("usm_qp.alpha", "usm_qp.beta"), ("usm_qp.beta", "usm_qp.alpha")}
    assert find_cycle(edges) in (["usm_qp.alpha", "usm_qp.beta", "usm_qp.alpha"],
                                 ["usm_qp.beta", "usm_qp.alpha", "usm_qp.beta"])
    assert find_cycle([("a", "b"), ("b", "c"), ("a", "c")]) is None
    upward = dependencies({"usm_qp.kinematics.k": ("from usm_qp.control import z\n", False),
                           "usm_qp.control": ("from usm_qp.kinematics import k\n", True)})
    assert layer_violations(upward) == [
        "usm_qp.kinematics imports usm_qp.control, a higher layer, at usm_qp.kinematics.k:1"]
    assert layer_violations({("usm_qp.new", "usm_qp.errors"): ["usm_qp.new:1"]}) == [
        "usm_qp.new is in no layer (add it to LAYERS)"]
    # `from usm_qp import solvers` is the module usm_qp.solvers, not the namespace
    assert set(dependencies({"usm_qp.control.a": ("from usm_qp import solvers\n", False),
                             "usm_qp.solvers": ("", False)})) == {
        ("usm_qp.control", "usm_qp.solvers")}

    # a long function, unless it is a compiled kernel of the project's decorator
    body = "".join(f"    x{i} = {i}\n" for i in range(60))
    assert [(n, length) for n, _, length in long_functions(f"def f():\n{body}")] == [("f", 61)]
    assert long_functions(f"def f():\n{body[:-11]}") == []  # 60 lines
    kernel = f"from usm_qp.jit import jit\n\n@jit\ndef f():\n{body}"
    assert long_functions(kernel) == []
    assert len(long_functions(f"from numba import njit as jit\n\n@jit\ndef f():\n{body}")) == 1
    nested = f"class A:\n    def m(self):\n{body.replace('    ', '        ')}        pass\n"
    assert [n for n, _, _ in long_functions(nested)] == ["m"]

    # citations of outside documents, in prose; names in code are not citations
    spec = "SP" + "EC"  # so that this file does not cite it
    cited = [f"# as in {spec} section 2", '"""see ' + "STY" + 'LE rule 3."""',
             "# fixed for " + "issue " + "16", "x = '../sha" + f"red/{spec}.md'",
             f"# per the {spec}"]
    for line in cited:
        assert external_references(line + "\n", python=True) != [], line
    assert external_references(f"thrusters = [3]  # numbered as in {spec} 2\n",
                               python=False) != []
    legitimate = [f"{spec} = USMSpec(name='probe')", f"path.write_text(usm_xml({spec}))",
                  "OBSTACLE_STYLE = 'rgba'", "spec = importlib.util.spec_from_file_location(x)",
                  f"f(**{spec})  # the generator's spec", "# thesis eq. 4.16, chapter 4"]
    for line in legitimate:
        assert external_references(line + "\n", python=True) == [], line
    assert external_references(f"{spec} = USMSpec(...)\n", python=False) == []
