"""The project's structure: no import circle between the package's modules (deferred imports
included), no Python or Rust source file over 600 lines, one table of estimators
(docs/architecture.md)."""

import ast
import pathlib

import dynavar

PKG = pathlib.Path(dynavar.__file__).parent


def _imports() -> dict:
    graph = {}
    for f in PKG.rglob("*.py"):
        parts = list(f.relative_to(PKG).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        mod = ".".join(parts[:-1] if is_pkg else parts)
        base = parts[:-1]  # the package the module is in
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level >= 1:
                parent = base[: len(base) - (node.level - 1)]
                names = [node.module] if node.module else [a.name for a in node.names]
                deps |= {".".join(parent + [n]) for n in names}
        graph[mod] = deps
    known = set(graph)

    def resolve(d):
        while d and d not in known:
            d = d.rsplit(".", 1)[0] if "." in d else ""
        return d

    return {m: {resolve(d) for d in deps} - {m, "", "__init__"} for m, deps in graph.items()}


def test_no_import_circle():
    graph = _imports()
    state = {}
    circles = []

    def visit(m, path):
        state[m] = "open"
        for d in sorted(graph.get(m, ())):
            if d == "" or d not in graph:
                continue
            if state.get(d) == "open":
                circles.append(path[path.index(d):] + [d])
            elif d not in state:
                visit(d, path + [d])
        state[m] = "done"

    for m in sorted(graph):
        if m and m not in state:
            visit(m, [m])
    assert not circles, circles


def test_no_python_source_over_600_lines():
    long = {str(f.relative_to(PKG)): n for f in PKG.rglob("*.py") if (n := len(f.read_text().splitlines())) > 600}
    assert not long, long


def test_the_estimator_tables_come_from_the_core():
    # one table (the core's SPECS): the names, long names and families Python uses are its rows,
    # and the families are those of NIST SP 1065 (order, unmodified, overlapping, id order)
    from dynavar import _core, classes, static

    rows = _core.estimators()
    assert static.ESTIMATORS == tuple(r[0] for r in rows) == ("adev", "oadev", "mdev", "tdev", "hdev", "ohdev", "totdev")
    assert static._LONG_NAMES["mdev"] == "modified Allan deviation"
    assert classes._FAMILY == {"adev": (2, True, False, 2), "oadev": (2, True, True, 2), "mdev": (2, False, True, 2),
                               "tdev": (2, False, True, 2), "hdev": (3, True, False, 3), "ohdev": (3, True, True, 3),
                               "totdev": (2, True, True, 2)}


def test_no_rust_source_over_600_lines():
    crates = pathlib.Path(__file__).resolve().parents[1] / "crates"
    files = [f for f in crates.rglob("*.rs") if "target" not in f.parts]
    assert files, "the crates are beside the tests"
    long = {str(f.relative_to(crates)): n for f in files if (n := len(f.read_text().splitlines())) > 600}
    assert not long, long
