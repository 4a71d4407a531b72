"""Docstrings and type stubs describe the API that exists."""
import ast
import inspect
import os
import pydoc
import re
from pathlib import Path

import pytest


def _stub_tree(sl):
    stub = Path(sl.__file__).with_name("__init__.pyi")
    assert stub.is_file(), stub
    return ast.parse(stub.read_text())


def _runtime_params(obj):
    if getattr(obj, "__text_signature__", None):  # a plain CPython method
        return list(inspect.signature(obj).parameters)
    # pybind11 puts "name(arg: type, ...) -> type" first in __doc__.
    first = (obj.__doc__ or "").strip().splitlines()[0]
    return re.findall(r"(\w+): ", first.split("->")[0])


def test_every_public_name_has_a_stub_and_the_stubs_match(sl):
    tree = _stub_tree(sl)
    stubbed = {node.name: node for node in tree.body if isinstance(node, (ast.ClassDef, ast.FunctionDef))}
    public = [n for n in sl.__all__ if not n.startswith("__")]
    assert sorted(public) == sorted(stubbed), "stubs and __all__ disagree"
    for name, node in stubbed.items():
        runtime = getattr(sl, name)
        if isinstance(node, ast.FunctionDef):
            stub_args = [a.arg for a in node.args.args + node.args.kwonlyargs]
            assert stub_args == _runtime_params(runtime), name
            continue
        runtime_members = {m for m in dir(runtime) if not m.startswith("_")}
        stub_members = {m.name for m in node.body if isinstance(m, ast.FunctionDef) and not m.name.startswith("_")}
        assert stub_members == runtime_members, name
        for member in node.body:
            if isinstance(member, ast.FunctionDef) and member.name == "__init__":
                stub_args = [a.arg for a in member.args.args + member.args.kwonlyargs]
                assert stub_args == _runtime_params(runtime.__init__), name
            elif isinstance(member, ast.FunctionDef) and not member.decorator_list:
                stub_args = [a.arg for a in member.args.args + member.args.kwonlyargs]
                assert stub_args == _runtime_params(getattr(runtime, member.name)), f"{name}.{member.name}"
            elif isinstance(member, ast.FunctionDef) and any(
                    isinstance(d, ast.Name) and d.id == "staticmethod" for d in member.decorator_list):
                stub_args = [a.arg for a in member.args.args + member.args.kwonlyargs]
                assert stub_args == _runtime_params(getattr(runtime, member.name)), f"{name}.{member.name}"


@pytest.mark.parametrize("name", ["Emulator", "Controller", "compile", "verify", "run_states"])
def test_help_explains_every_argument(sl, name):
    obj = getattr(sl, name)
    text = pydoc.render_doc(obj, renderer=pydoc.plaintext)
    params = _runtime_params(obj.__init__ if inspect.isclass(obj) else obj)
    for param in params:
        if param == "self":
            continue
        # Each argument is named at the start of a line of the explanation.
        assert re.search(rf"^\s*\|?\s*{param}[:,]", text, re.M), f"help({name}) does not explain {param}"


def test_exceptions_are_standard_types(sl, tmp_path):
    with pytest.raises(OSError):
        sl.Program.load(tmp_path / "x.lnet")
