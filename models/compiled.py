"""Compiled kernels where a build put them, the Python source where they cannot load.

An FMU build may compile the modules of ``kernels`` (the same source, compiled with
Cython) and put the extension modules next to the source with a manifest,
``kernels/compiled.json``. :func:`use_compiled` (called by the ``models`` package as it is
imported) reads it and puts a finder before Python's own, which loads each listed module
from its extension module; where that is not possible (an extension module built for
another platform or Python, a missing or broken file) the module's source runs instead
and :func:`fallback_notice` says which modules and why. Without a manifest (the source
tree of the project) nothing changes.
"""
from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

#: The manifest of the compiled modules in a kernels package folder.
MANIFEST = "compiled.json"
#: Why a listed module (or a package's manifest) runs from its source, by full module name.
_FALLBACKS: dict[str, str] = {}


class _Loader(importlib.abc.Loader):
    """The extension module of a kernel, or its source if the extension module does not load."""

    def __init__(self, extension: Path, source: Path) -> None:
        self.extension = importlib.machinery.ExtensionFileLoader("", str(extension))
        self.source = source
        self.compiled = True

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        try:
            return self.extension.create_module(spec)
        except ImportError as exc:
            _FALLBACKS[spec.name] = f"{Path(spec.origin).name} does not load: {exc}"
            self.compiled = False
            return None  # a plain module, for the source

    def exec_module(self, module: ModuleType) -> None:
        if self.compiled:
            self.extension.exec_module(module)
            return
        module.__file__ = str(self.source)
        importlib.machinery.SourceFileLoader(module.__name__, str(self.source)).exec_module(module)


class _Finder(importlib.abc.MetaPathFinder):
    """Finds the compiled kernels of one package (full module name -> extension module)."""

    def __init__(self, package: str, folder: Path, manifest: dict) -> None:
        self.kernels_package, self.folder = package, folder
        self.suffix = str(manifest.get("suffix", ""))
        self.modules = {f"{package}.{name}" for name in manifest.get("modules", [])}

    def find_spec(self, fullname: str, path=None, target=None) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.modules:
            return None
        stem = fullname.rpartition(".")[2]
        extension, source = self.folder / (stem + self.suffix), self.folder / f"{stem}.py"
        if self.suffix not in importlib.machinery.EXTENSION_SUFFIXES:
            _FALLBACKS[fullname] = (f"compiled for {self.suffix!r}, this Python loads "
                                    f"{' '.join(importlib.machinery.EXTENSION_SUFFIXES)}")
        elif not extension.is_file():
            _FALLBACKS[fullname] = f"{extension.name} is missing"
        else:
            return importlib.util.spec_from_file_location(fullname, extension, loader=_Loader(extension, source))
        return None  # the source, found by Python's own finder


def use_compiled(package: str, folder: str | Path) -> None:
    """Load the compiled modules of a kernels package (its name and folder) where its
    manifest lists them; nothing if it has no manifest."""
    folder = Path(folder)
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
    except FileNotFoundError:
        return
    except (OSError, ValueError) as exc:
        _FALLBACKS[package] = f"{MANIFEST} cannot be read: {exc}"
        return
    # one finder per package name: a package imported again (its modules removed from
    # sys.modules, as a build does) replaces the finder of its earlier copy
    sys.meta_path[:] = [f for f in sys.meta_path if getattr(f, "kernels_package", None) != package]
    sys.meta_path.insert(0, _Finder(package, folder, manifest if isinstance(manifest, dict) else {}))


def fallback_notice() -> str | None:
    """One sentence on the compiled kernels that run from their source instead, and why (None if none)."""
    if not _FALLBACKS:
        return None
    modules: dict[str, list[str]] = {}
    for name, why in sorted(_FALLBACKS.items()):
        modules.setdefault(why, []).append(name.rpartition(".")[2])
    reasons = "; ".join(f"{', '.join(names)}: {why}" for why, names in modules.items())
    return f"kernels run as Python source (same results, slower): {reasons}"
