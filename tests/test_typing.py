"""The typed surface: the stub of the compiled core names exactly what the core exports, with
the same parameters, and the package is marked as typed (PEP 561)."""

import ast
import importlib.resources
import inspect

import dynavar._core as core


def _stub():
    path = importlib.resources.files("dynavar") / "_core.pyi"
    tree = ast.parse(path.read_text())
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    classes = {n.name for n in tree.body if isinstance(n, ast.ClassDef)}
    return funcs, classes


def test_the_stub_names_every_export_of_the_core():
    funcs, classes = _stub()
    exported = {n for n in dir(core) if not n.startswith("__")}
    callables = {n for n in exported if callable(getattr(core, n)) and not isinstance(getattr(core, n), type)}
    types = {n for n in exported if isinstance(getattr(core, n), type)}
    assert set(funcs) == callables
    assert classes == types


def test_the_stub_has_the_parameters_of_each_function():
    funcs, _ = _stub()
    for name, node in funcs.items():
        assert getattr(core, name).__text_signature__, name  # pyo3 records every signature
        got = list(inspect.signature(getattr(core, name)).parameters)
        assert got == [a.arg for a in node.args.args], name


def test_the_package_is_marked_typed():
    assert (importlib.resources.files("dynavar") / "py.typed").is_file()
