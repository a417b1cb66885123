"""A restricted unpickler for the pickles ConceptGraphs writes (detections, saved maps).

A pickle names the callables that rebuild its objects, and loading one calls them: a file from
elsewhere can run any code. `SafeUnpickler.find_class` admits only what such files hold:

- NumPy arrays, dtypes and scalars (`numpy.core` / `numpy._core` names of NumPy 1.x and 2.x,
  mapped to the installed NumPy), and the public `numpy.frombuffer`, `numpy.array` and
  `numpy.reshape` our own exports use (`synth.exports.common.portable_pickle`);
- plain builtins (containers, numbers, strings), `collections` containers, `typing.Any` (which
  omegaconf stores as a type), `copyreg._reconstructor` and `_codecs.encode` (old protocols);
- every `omegaconf.*` class (the Hydra config ConceptGraphs saves, and its nodes) and the
  `PIL.Image.Image` crops of its detection files, each replaced by an inert stand-in that only
  keeps its pickled state: omegaconf need not be installed and nothing of theirs runs.

Anything else is refused with an InputError naming `module.name`.
"""

from __future__ import annotations

import _compat_pickle
import gzip
import io
import pickle
import zlib
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from s3dsg.errors import InputError

_NUMPY_CORE = {
    "multiarray": {"_reconstruct", "scalar"},
    "numeric": {"_frombuffer"},
}
_NUMPY_PUBLIC = {
    "ndarray", "dtype", "frombuffer", "array", "reshape",
    "bool_", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
    "float16", "float32", "float64", "complex64", "complex128", "str_", "bytes_",
}  # fmt: skip
_ALLOWED = {
    "builtins": {
        "dict", "list", "tuple", "set", "frozenset", "str", "bytes", "bytearray", "int", "float",
        "complex", "bool", "slice", "range", "object",
    },
    "collections": {"OrderedDict", "defaultdict", "deque", "Counter"},
    "typing": {"Any"},
    "copyreg": {"_reconstructor"},
    "_codecs": {"encode"},
}  # fmt: skip
_STAND_IN_MODULES = ("omegaconf", "PIL")


class StandIn(dict):
    """An inert stand-in for a class we will not import: keeps the pickled state, nothing else.

    A dict subclass, so pickled dict items (rare) land in it too. `state` holds what the class's
    `__setstate__` would have received; `args` what its constructor would have."""

    original = "?"

    def __new__(cls, *args: Any, **kwargs: Any):
        self = super().__new__(cls)
        self.args = args
        self.state = None
        return self

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__()

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __reduce__(self):  # pickling a stand-in again is not supported
        raise TypeError(f"a stand-in for {self.original} cannot be pickled")

    def __repr__(self) -> str:
        return f"<stand-in for {self.original}>"


@cache
def stand_in(module: str, name: str) -> type[StandIn]:
    """One stand-in class per refused-to-import class, named after it."""
    return type(name, (StandIn,), {"original": f"{module}.{name}", "__module__": __name__})


def config_value(obj: Any) -> Any:
    """Plain Python of an omegaconf stand-in (DictConfig -> dict, ListConfig -> list, a value node
    -> its value); anything else unchanged (lists and dicts converted item by item)."""
    if isinstance(obj, StandIn):
        state = obj.state if isinstance(obj.state, dict) else {}
        if "_content" in state:
            return config_value(state["_content"])
        if "_val" in state:
            return config_value(state["_val"])
        return dict(obj)
    if isinstance(obj, dict):
        return {k: config_value(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [config_value(v) for v in obj]
    return obj


class SafeUnpickler(pickle.Unpickler):
    """`pickle.Unpickler` whose `find_class` admits only the names listed in the module docstring."""

    def find_class(self, module: str, name: str) -> Any:
        # Protocols 0-2 name Python 2's modules (`__builtin__`, `copy_reg`): map them as pickle does.
        if (module, name) in _compat_pickle.NAME_MAPPING:
            module, name = _compat_pickle.NAME_MAPPING[(module, name)]
        elif module in _compat_pickle.IMPORT_MAPPING:
            module = _compat_pickle.IMPORT_MAPPING[module]
        if module.split(".")[0] in _STAND_IN_MODULES:
            return stand_in(module, name)
        if module in _ALLOWED and name in _ALLOWED[module]:
            return super().find_class(module, name)
        if module == "numpy" and name in _NUMPY_PUBLIC:
            return getattr(np, name)
        package, _, submodule = module.rpartition(".")
        if package in ("numpy.core", "numpy._core") and name in _NUMPY_CORE.get(submodule, ()):
            return _numpy_core(submodule, name)
        raise InputError(
            f"refused to load {module}.{name}: such files hold only arrays, builtins and configs"
        )


def _numpy_core(submodule: str, name: str) -> Any:
    """The installed NumPy's own function, whichever of `numpy.core` / `numpy._core` it lives in."""
    from importlib import import_module

    core = "numpy._core" if int(np.__version__.split(".")[0]) >= 2 else "numpy.core"
    return getattr(import_module(f"{core}.{submodule}"), name)


def loads(data: bytes, what: str = "pickle") -> Any:
    """Unpickle bytes with `SafeUnpickler`; InputError (naming `what`) for anything refused or corrupt."""
    try:
        return SafeUnpickler(io.BytesIO(data)).load()
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None
    except (
        pickle.UnpicklingError,
        EOFError,
        ValueError,
        TypeError,
        AttributeError,
        IndexError,
        KeyError,
        OverflowError,
        MemoryError,
    ) as exc:
        raise InputError(f"{what}: corrupt pickle: {exc}") from None


def load_pickle_gz(path: str | Path) -> Any:
    """A gzip'd pickle file (`*.pkl.gz`, or a plain pickle) loaded with `SafeUnpickler`."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: unreadable: {exc}") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error) as exc:
            raise InputError(f"{path}: corrupt gzip: {exc}") from None
    return loads(raw, str(path))
