"""Package hygiene: signatures (the stub against the runtime, one set of defaults), docstrings,
the version, the metadata, the napari plugin's use of public API only."""

from __future__ import annotations

import ast
import importlib.metadata
import importlib.resources
import inspect
import re

import numpy as np
import pytest

import brickcast
from brickcast import _brickcast
from conftest import REPO, phantom

PYTHON = REPO / "python"


def stub_functions() -> dict:
    """The stub's functions and methods by qualified name ("open", "Renderer.render", ...)."""
    text = importlib.resources.files("brickcast").joinpath("_brickcast.pyi").read_text()
    tree = ast.parse(text)
    out = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = node
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef):
                    out[f"{node.name}.{item.name}"] = item
    return out


def stub_parameters(fn: ast.FunctionDef) -> list:
    """(name, kind, default) of a stub function's parameters, `self` left out."""
    a = fn.args
    P = inspect.Parameter
    params = []
    positional = a.posonlyargs + a.args
    defaults = [P.empty] * (len(positional) - len(a.defaults)) + [ast.literal_eval(d) for d in a.defaults]
    for i, (arg, d) in enumerate(zip(positional, defaults)):
        kind = P.POSITIONAL_ONLY if i < len(a.posonlyargs) else P.POSITIONAL_OR_KEYWORD
        params.append((arg.arg, kind, d))
    if a.vararg:
        params.append((a.vararg.arg, P.VAR_POSITIONAL, P.empty))
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        params.append((arg.arg, P.KEYWORD_ONLY, P.empty if d is None else ast.literal_eval(d)))
    if a.kwarg:
        params.append((a.kwarg.arg, P.VAR_KEYWORD, P.empty))
    return [p for p in params if p[0] != "self"]


def runtime_parameters(obj) -> list:
    return [(p.name, p.kind, p.default) for p in inspect.signature(obj).parameters.values()
            if p.name != "self"]


def runtime(qualname: str):
    obj = _brickcast
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


# The stub's entries that are data-less helpers whose signature the stub leaves open.
OPEN_SIGNATURES = {"from_array_native", "write_store_native", "Renderer._read_region",
                   "Progressive.__iter__", "Progressive.__next__"}


def test_the_stub_matches_every_runtime_signature():
    stubs = stub_functions()
    assert {"open", "Renderer.render", "Renderer.render_progressive"} <= set(stubs)
    checked = 0
    for name, fn in stubs.items():
        obj = runtime(name)  # every function of the stub exists
        is_property = any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list)
        if name in OPEN_SIGNATURES or is_property:
            continue
        assert stub_parameters(fn) == runtime_parameters(obj), name
        checked += 1
    assert checked >= 5
    # Every public name of the native module is in the stub, and every name of the stub here.
    text = importlib.resources.files("brickcast").joinpath("_brickcast.pyi").read_text()
    declared = set()
    for node in ast.parse(text).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            declared.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            declared.add(node.target.id)
    public = {n for n in dir(_brickcast) if not n.startswith("_")} | {"__version__"}
    assert public <= declared | {"Renderer", "Progressive"}, public - declared
    assert {n for n in declared if n[0].isupper() and n.isupper()} <= public


def test_render_and_render_progressive_share_one_signature_whose_defaults_are_the_real_ones():
    sig = inspect.signature(brickcast.Renderer.render)
    assert sig == inspect.signature(brickcast.Renderer.render_progressive)
    params = [p for p in sig.parameters.values() if p.name != "self"]
    assert params and all(p.kind is p.KEYWORD_ONLY for p in params)
    # Passing every default the signature shows gives the image of passing none: the shown
    # defaults are the ones the renderer uses (and each name is one it takes).
    r = brickcast.from_array(phantom((20, 24, 28)), brick=8)
    shown = {p.name: p.default for p in params}
    shown["size"] = (24, 20)
    want = r.render(size=(24, 20))
    assert np.array_equal(r.render(**shown), want)
    *_, (_, last) = r.render_progressive(**shown)
    assert np.array_equal(last, want)
    with pytest.raises(TypeError):
        r.render(colour="red")


def test_the_renderer_class_has_its_own_docstring():
    doc = brickcast.Renderer.__doc__
    assert doc.startswith("A renderer kept open on one volume"), doc
    assert "Voxels" not in doc and "macro" not in doc
    assert "A renderer kept open on one volume" in inspect.getdoc(brickcast.Renderer)
    assert brickcast.Progressive.__doc__.startswith("The iterator")
    for method in ("render", "render_progressive", "level"):
        assert getattr(brickcast.Renderer, method).__doc__, method


def test_from_array_write_store_and_convert_share_the_cli_defaults(tmp_path, cli):
    for fn in (brickcast.from_array, brickcast.write_store, brickcast.convert):
        p = inspect.signature(fn).parameters
        assert p["halo"].default == brickcast.DEFAULT_HALO, fn.__name__
        assert p["brick"].default == brickcast.DEFAULT_BRICK, fn.__name__
        assert p["levels"].default == "auto", fn.__name__
    assert inspect.signature(brickcast.open).parameters["brick"].default == brickcast.DEFAULT_BRICK
    # brickcast convert's own defaults.
    text = cli("convert", "--help").stdout
    halo = re.search(r"--halo\b[^\[]*\[default: (\d+)\]", text)
    brick = re.search(r"--brick\b[^\[]*\[default: (\d+)\]", text)
    assert halo and brick, text
    assert int(halo.group(1)) == brickcast.DEFAULT_HALO
    assert int(brick.group(1)) == brickcast.DEFAULT_BRICK
    # And the stores are the same: an array stored with the defaults equals the CLI's.
    vol = phantom((12, 10, 14))
    raw = tmp_path / "v.raw"
    vol.tofile(raw)
    cli("convert", raw, "--dims", "14,10,12", "--dtype", "u8", "-o", tmp_path / "cli.bcs")
    brickcast.write_store(vol, tmp_path / "py.bcs")
    brickcast.convert(raw, tmp_path / "conv.bcs", dims=(14, 10, 12), dtype="u8")
    assert (tmp_path / "py.bcs").read_bytes() == (tmp_path / "cli.bcs").read_bytes()
    assert (tmp_path / "conv.bcs").read_bytes() == (tmp_path / "cli.bcs").read_bytes()
    assert brickcast.from_array(vol).info["halo"] == brickcast.DEFAULT_HALO


def cargo_value(path, section: str, key: str) -> str:
    """`key = "..."` in `[section]` of a Cargo.toml (no TOML parser before Python 3.11)."""
    text = path.read_text()
    m = re.search(rf"^\[{re.escape(section)}\]\s*$(.*?)(?=^\[|\Z)", text, re.M | re.S)
    assert m, f"{path}: no [{section}]"
    v = re.search(rf'^{key}\s*=\s*"([^"]*)"', m.group(1), re.M)
    assert v, f"{path}: no {key} in [{section}]"
    return v.group(1)


def test_one_version_and_one_rust_version():
    version = cargo_value(PYTHON / "Cargo.toml", "package", "version")
    assert brickcast.__version__ == version
    assert importlib.metadata.version("brickcast") == version
    assert cargo_value(REPO / "Cargo.toml", "workspace.package", "version") == version
    assert not re.search(r"^version\s*=", (PYTHON / "pyproject.toml").read_text(), re.M)
    assert (cargo_value(PYTHON / "Cargo.toml", "package", "rust-version")
            == cargo_value(REPO / "Cargo.toml", "workspace.package", "rust-version"))


def test_the_metadata_says_napari():
    classifiers = importlib.metadata.metadata("brickcast").get_all("Classifier")
    assert "Framework :: napari" in classifiers


def test_the_napari_plugin_uses_public_napari_api_only():
    source = importlib.resources.files("brickcast").joinpath("_napari.py").read_text()
    code = ast.parse(source)
    private = [
        f"line {n.lineno}: .{n.attr}"
        for n in ast.walk(code)
        if isinstance(n, ast.Attribute) and n.attr.startswith("_") and not n.attr.startswith("__")
        # The plugin's own objects' attributes (self._renders) are not napari's.
        and not (isinstance(n.value, ast.Name) and n.value.id == "self")
    ]
    assert private == [], private
