"""Every public object of amfc has a numpydoc docstring whose examples run, and the stubs match."""

import doctest
import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import amfc

ROOT = Path(__file__).resolve().parents[3]


def public_objects():
    """(qualified name, object) for the module, every name in __all__ but the version and the
    exceptions, and every public method and property of the classes."""
    yield "amfc", amfc
    for name in amfc.__all__:
        obj = getattr(amfc, name)
        if name == "__version__" or (inspect.isclass(obj) and issubclass(obj, BaseException)):
            continue
        yield f"amfc.{name}", obj
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and attr != "COLUMNS":
                    # getattr unwraps staticmethods; properties stay descriptors.
                    if not type(member).__name__ == "getset_descriptor":
                        member = getattr(obj, attr)
                    yield f"amfc.{name}.{attr}", member


PUBLIC = list(public_objects())
# Callables and classes carry Parameters/Returns and an example; properties a one-line docstring.
WITH_EXAMPLES = [
    (name, obj) for name, obj in PUBLIC if not isinstance(obj, property) and type(obj).__name__ != "getset_descriptor"
]


@pytest.mark.parametrize("name,obj", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_every_public_object_has_a_docstring(name, obj):
    doc = inspect.getdoc(obj)
    assert doc and len(doc.strip()) > 10, name


# fig4a's AMFC design has two warnings, which the examples that simulate "amfc" issue.
@pytest.mark.filterwarnings("ignore::amfc.DesignWarning")
@pytest.mark.parametrize("name,obj", WITH_EXAMPLES, ids=[n for n, _ in WITH_EXAMPLES])
def test_docstring_examples_run(name, obj, monkeypatch):
    doc = inspect.getdoc(obj)
    assert "Examples\n--------\n>>> " in doc, f"{name} has no numpydoc Examples section"
    if callable(obj) and not inspect.isclass(obj) and name != "amfc":
        assert "Parameters\n----------" in doc or "Returns\n-------" in doc, name
    if "to_pandas" in name:
        pytest.importorskip("pandas")
    monkeypatch.chdir(ROOT)  # the examples name scenarios/fig4a.toml
    test = doctest.DocTestParser().get_doctest(doc, {}, name, None, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    out = []
    runner.run(test, out=out.append)
    assert runner.failures == 0, "".join(out)
    assert runner.tries > 0


def test_version_and_stubs_are_installed():
    assert amfc.__version__.count(".") == 2
    package = Path(amfc.__file__).parent
    assert (package / "py.typed").is_file()
    assert (package / "_amfc.pyi").is_file()


def test_stubs_match_the_module():
    # Never skipped: scripts/test.sh installs mypy, and a missing stubtest is a failure.
    assert importlib.util.find_spec("mypy") is not None, "pip install mypy: stubtest checks the stubs"
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "amfc._amfc"],
        cwd=ROOT / "target" if (ROOT / "target").is_dir() else None,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr


# docs/python.md, the API guide: every example in it runs, with its output checked.
GUIDE = ROOT / "docs" / "python.md"


def python_blocks(text):
    """The bodies of the ```python blocks of a markdown text."""
    blocks, inside, body = [], False, []
    for line in text.splitlines():
        if line.strip() == "```python":
            inside, body = True, []
        elif inside and line.strip() == "```":
            inside = False
            blocks.append("\n".join(body) + "\n")
        elif inside:
            body.append(line)
    return blocks


def test_every_python_example_of_the_guide_is_a_doctest():
    blocks = python_blocks(GUIDE.read_text())
    assert len(blocks) >= 10
    for block in blocks:
        assert block.lstrip().startswith(">>> "), f"an example that would not run:\n{block}"


@pytest.mark.filterwarnings("ignore::amfc.DesignWarning")
def test_the_guides_examples_run(monkeypatch):
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    pytest.importorskip("control")
    monkeypatch.chdir(ROOT)
    # One session, in order: later examples use the names of earlier ones.
    text = "\n".join(python_blocks(GUIDE.read_text()))
    test = doctest.DocTestParser().get_doctest(text, {}, "docs/python.md", str(GUIDE), 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    out = []
    runner.run(test, out=out.append)
    assert runner.failures == 0, "".join(out)
    assert runner.tries > 40
