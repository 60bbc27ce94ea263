"""Build the API reference from the docstrings (pdoc) into OUT; exit 1 on any warning.

    python .ci/api_docs.py OUT      # needs the docs extra: pip install -e ".[docs]"

Every public module of ftc_pin is rendered, Google-style docstrings, into OUT/index.html and one
page per module. A warning pdoc gives (a docstring it cannot read, a name it cannot resolve, a
module that fails to import) fails the build, with one exception: pdoc issue #765 (open), which
warns about every ``typing.NamedTuple`` whose fields are annotated under
``from __future__ import annotations``, because the constructor ``NamedTuple`` generates has
``collections``' namespace, not the module's; nothing in the docstrings can change that, so
those warnings are counted and listed with ``-v``, and only for classes that are NamedTuples.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys
import warnings
from pathlib import Path

#: pdoc's text for an annotation it could not evaluate (pdoc/doc_types.py, safe_eval_type).
ANNOTATION = re.compile(r"Error parsing type annotation .* for (?P<owner>[\w.]+)\.__init__\. ")


#: Modules left out: importing them does work (the fork server's warm-up runs a simulation).
EXCLUDED = ("ftc_pin.campaign.warm", "ftc_pin.__main__")


def public_modules(package: str = "ftc_pin") -> list[str]:
    """The package and its public modules (no part of the dotted name starting with "_")."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, prefix=package + "."):
        if (info.name not in EXCLUDED
                and not any(part.startswith("_") for part in info.name.split("."))):
            names.append(info.name)
    return names


def specs_for(modules: list[str]) -> list[str]:
    """The fewest of ``modules`` whose expansion by pdoc covers them all, each once.

    A package brings its submodules, unless its ``__all__`` leaves them out; the excluded
    modules are left out of every expansion.
    """
    from pdoc.extract import walk_specs

    specs: list[str] = []
    covered: set[str] = set()
    for name in modules:
        if name not in covered:
            specs.append(name)
            covered.update(walk_specs([name, *(f"!{re.escape(x)}$" for x in EXCLUDED)]))
    return specs + [f"!{re.escape(x)}$" for x in EXCLUDED]


def is_namedtuple_issue(message: str) -> bool:
    """True for pdoc #765: an unevaluated annotation of a NamedTuple's generated constructor."""
    match = ANNOTATION.search(message)
    if match is None:
        return False
    module, _, name = match["owner"].rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return False
    return isinstance(cls, type) and issubclass(cls, tuple) and hasattr(cls, "_fields")


def main(argv: list[str] | None = None) -> int:
    """Build the reference into OUT; 1 when pdoc gave a warning other than #765's, else 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the folder to write the HTML into")
    parser.add_argument("-v", "--verbose", action="store_true", help="list pdoc #765's warnings too")
    args = parser.parse_args(argv)
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="google", show_source=False)
    modules = public_modules()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*specs_for(modules), output_directory=args.out)
    known = [str(w.message) for w in caught if is_namedtuple_issue(str(w.message))]
    bad = [f"{w.category.__name__}: {w.message} ({Path(w.filename).name}:{w.lineno})"
           for w in caught if not is_namedtuple_issue(str(w.message))]
    for line in bad:
        print(line, file=sys.stderr)
    if args.verbose:
        for line in known:
            print(f"pdoc #765: {line}", file=sys.stderr)
    pages = sum(1 for _ in args.out.rglob("*.html"))
    print(f"API reference: {pages} pages of {len(modules)} modules in {args.out}; "
          f"{len(bad)} warnings, {len(known)} of pdoc #765 (NamedTuple constructors) set aside")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
