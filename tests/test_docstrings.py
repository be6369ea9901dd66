"""Every public function and method of tendonvib documents its arguments in a numpydoc
``Parameters`` section, as python-control's ``docstrings_test.py`` checks; every module declares
its public names in ``__all__``; and the block plug-in contract (the ``tendonvib.blocks`` entry
point: ``state``, ``set_state``, ``process``) is documented."""

import importlib
import inspect
import pkgutil
import re

import tendonvib


def documented_parameters(doc: str | None) -> set[str] | None:
    """The names a numpydoc ``Parameters`` section documents (None: the docstring has none)."""
    found = re.search(r"\n\s*Parameters\n\s*-+\n(.*?)(?:\n\s*\n\s*[A-Z][a-z]+\n\s*-+\n|\Z)", doc or "", re.S)
    if found is None:
        return None
    names = set()
    for line in found.group(1).splitlines():
        entry = re.match(r"^ {0,8}(\*{0,2}[A-Za-z_]\w*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s*(?::|$)", line)
        if entry:
            names |= {name.strip().lstrip("*") for name in entry.group(1).split(",")}
    return names


def modules():
    """Every module of the package but the ``python -m tendonvib`` entry."""
    for info in pkgutil.walk_packages(tendonvib.__path__, "tendonvib."):
        if not info.name.endswith("__main__"):
            yield info.name, info.ispkg, importlib.import_module(info.name)


def public_callables():
    """(qualified name, function) for every public function and every public method (and
    ``__init__``) of a public class, public meaning listed in the module's ``__all__``."""
    for name, _, module in modules():
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr)
            if inspect.isfunction(obj) and obj.__module__ == module.__name__:
                yield f"{name}.{attr}", obj
            elif inspect.isclass(obj) and obj.__module__ == module.__name__:
                for key, member in vars(obj).items():
                    if inspect.isfunction(member) and (key == "__init__" or not key.startswith("_")):
                        yield f"{name}.{attr}.{key}", member


def arguments(function) -> list[str]:
    return [p for p in inspect.signature(function).parameters if p not in ("self", "cls")]


def undocumented(qualname: str, function) -> list[str]:
    """The arguments of ``function`` its docstring does not document. A class's ``__init__`` may
    document them in the class's docstring, as numpydoc allows."""
    doc = function.__doc__
    if qualname.endswith(".__init__"):
        owner = function.__globals__[function.__qualname__.split(".")[0]]
        doc = (owner.__doc__ or "") + "\n" + (doc or "")
    documented = documented_parameters(doc) or set()
    return [p for p in arguments(function) if p not in documented]


#: Public functions whose docstrings predate the numpydoc rule. The list may only shrink: a
#: function documented since fails here too, so that it is taken off.
UNDOCUMENTED: set[str] = set()

#: Modules that do not yet declare ``__all__``. The list may only shrink.
NO_ALL: set[str] = set()


def test_every_module_declares_its_public_names():
    missing = sorted(n for n, ispkg, m in modules() if not ispkg and not hasattr(m, "__all__") and n not in NO_ALL)
    assert missing == [], "modules without __all__"
    declared = sorted(n for n, _, m in modules() if n in NO_ALL and hasattr(m, "__all__"))
    assert declared == [], "these declare __all__ now: take them off NO_ALL"
    for name, _, module in modules():
        absent = [a for a in getattr(module, "__all__", ()) if not hasattr(module, a)]
        assert absent == [], f"{name}.__all__ names what the module does not define"


def test_every_public_function_documents_its_arguments():
    missing, listed_but_documented = [], []
    for qualname, function in public_callables():
        absent = undocumented(qualname, function)
        if qualname in UNDOCUMENTED:
            if not absent:
                listed_but_documented.append(qualname)
        elif absent:
            missing.append(f"{qualname}: {', '.join(absent)}")
    assert missing == [], "arguments the docstring does not document"
    assert listed_but_documented == [], "documented now: take them off UNDOCUMENTED"


def test_the_list_names_only_public_functions():
    public = {qualname for qualname, _ in public_callables()}
    not_checked = {q for q in UNDOCUMENTED if q.rsplit(".", 2)[0] not in NO_ALL and q.rsplit(".", 1)[0] not in NO_ALL}
    assert sorted(not_checked - public) == [], "not public (or gone): take them off UNDOCUMENTED"


def test_the_block_contract_is_documented():
    from tendonvib.cosim import blocks

    contract = blocks.Block if hasattr(blocks, "Block") else None
    assert contract is not None, "tendonvib.cosim.blocks defines the plug-in contract as Block"
    for method in ("state", "set_state", "process"):
        assert getattr(contract, method).__doc__, f"Block.{method} has no docstring"


def test_the_examples_run():
    """Every docstring's example runs and prints what it shows (numpy's repr as this numpy
    prints it), as ``pytest --doctest-modules tendonvib`` would run them."""
    import doctest

    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tried = 0
    for _, _, module in modules():
        for test in finder.find(module):
            if test.examples:
                runner.run(test, out=lambda text: None)
                tried += 1
    result = runner.summarize(verbose=False)
    assert result.failed == 0, (
        f"{result.failed} of {result.attempted} examples fail (pytest --doctest-modules tendonvib)"
    )
    assert tried >= 100
