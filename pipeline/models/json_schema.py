"""Pydantic models as strict JSON schemas (OpenAI structured outputs), and back.

OpenAI's strict mode wants every object closed (`additionalProperties: false`) with every
property listed in `required`; a field that may be left out becomes a union with null, and the
null is dropped again before validation (`drop_optional_nulls`) so the model's default applies.
`$ref`s are inlined (a `$ref` may carry no sibling keywords there, and inlined schemas read the
same on vLLM and Ollama); only a recursive definition is kept under `$defs`. `default` is
removed: strict mode has no use for it. The `openai` package has a similar helper, but it is
private (`openai.lib._pydantic`) and leaves optional fields non-nullable.
"""

from __future__ import annotations

import copy
from typing import Any

from pydantic import BaseModel

_DROPPED = ("default",)


def strict_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The strict JSON schema of `model`'s answers."""
    root = model.model_json_schema()
    defs: dict[str, Any] = root.pop("$defs", {})
    kept: dict[str, Any] = {}
    out = _strict(root, defs, (), kept)
    if kept:
        out["$defs"] = kept
    return out


def _ref_name(ref: str) -> str:
    if not ref.startswith("#/$defs/"):
        raise ValueError(f"unsupported $ref {ref!r}")
    return ref.removeprefix("#/$defs/")


def _strict(node: Any, defs: dict[str, Any], stack: tuple[str, ...], kept: dict[str, Any]) -> Any:
    if isinstance(node, list):
        return [_strict(item, defs, stack, kept) for item in node]
    if not isinstance(node, dict):
        return node
    node = {k: v for k, v in node.items() if k not in _DROPPED}
    if "allOf" in node and len(node["allOf"]) == 1:  # pydantic's wrapper for a described $ref
        node = {**node.pop("allOf")[0], **node}
    if "$ref" in node:
        name = _ref_name(node.pop("$ref"))
        if name in stack:  # recursive: keep the reference, define it once
            if name not in kept:
                kept[name] = {}  # placeholder first, so the recursion ends
                kept[name] = _strict(defs[name], defs, (name,), kept)
            return {"$ref": f"#/$defs/{name}"}  # strict mode allows no siblings beside a $ref
        resolved = copy.deepcopy(defs[name])
        node = {**resolved, **node}  # the field's own description wins over the model's
        return _strict(node, defs, (*stack, name), kept)
    out: dict[str, Any] = {}
    for key, value in node.items():
        if key == "properties":
            out[key] = {name: _strict(sub, defs, stack, kept) for name, sub in value.items()}
        elif key in ("items", "anyOf", "oneOf", "allOf", "prefixItems", "not"):
            out[key] = _strict(value, defs, stack, kept)
        else:
            out[key] = value
    if out.get("type") == "object" or "properties" in out:
        props = out.get("properties", {})
        required = set(out.get("required", []))
        for name, sub in props.items():
            if name not in required and not _nullable(sub):
                props[name] = _with_null(sub)
        out["required"] = list(props)
        out["additionalProperties"] = False
    return out


def _nullable(node: dict[str, Any]) -> bool:
    kind = node.get("type")
    if kind == "null" or (isinstance(kind, list) and "null" in kind):
        return True
    return any(_nullable(option) for option in node.get("anyOf", []) if isinstance(option, dict))


def _with_null(node: dict[str, Any]) -> dict[str, Any]:
    # keep the description beside the union, where a reader of the schema finds it
    outer = {k: node[k] for k in ("description", "title") if k in node}
    inner = {k: v for k, v in node.items() if k not in outer}
    return {"anyOf": [inner, {"type": "null"}], **outer}


def drop_optional_nulls(data: Any, model: type[BaseModel]) -> Any:
    """`data` with the nulls removed that stand for "left out" in `strict_schema`'s unions.

    Only fields that have a default and do not themselves accept null lose their null, so the
    model's validation sees what it would have seen from a non-strict answer.
    """
    if not isinstance(data, dict):
        return data
    out = dict(data)
    for name, field in model.model_fields.items():
        key = field.alias or name
        if key not in out:
            continue
        value = out[key]
        if value is None and not field.is_required() and not _accepts_none(field.annotation):
            del out[key]
            continue
        sub = _submodel(field.annotation)
        if sub is not None:
            if isinstance(value, list):
                out[key] = [drop_optional_nulls(item, sub) for item in value]
            else:
                out[key] = drop_optional_nulls(value, sub)
    return out


def _accepts_none(annotation: Any) -> bool:
    import types
    import typing

    if annotation is None or annotation is type(None):
        return True
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_accepts_none(arg) for arg in typing.get_args(annotation))
    return annotation is Any


def _submodel(annotation: Any) -> type[BaseModel] | None:
    """The model inside `X`, `X | None`, `list[X]` or `list[X] | None`, if any."""
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _submodel(arg)
        if found is not None:
            return found
    return None
