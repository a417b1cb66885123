"""Check a stage with usd-core's own validators (`pxr.UsdValidation`)."""

from __future__ import annotations

from pathlib import Path

from synth.usd.read import open_stage


def validate_stage(path: Path, *, warnings: bool = False) -> list[str]:
    """Messages of every registered validator's errors, sorted; with `warnings`, theirs too.

    Each message is `<validator>: <message> [<prim or property paths>]`; warnings start with
    `warning: `. An empty list means the stage passed.
    """
    from pxr import UsdValidation

    stage = open_stage(Path(path))
    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    wanted = {UsdValidation.ValidationErrorType.Error: ""}
    if warnings:
        wanted[UsdValidation.ValidationErrorType.Warn] = "warning: "
    messages = [
        wanted[error.GetType()] + _describe(error)
        for error in context.Validate(stage)
        if error.GetType() in wanted
    ]
    return sorted(messages)  # validators run in parallel: their order is not stable


def _describe(error) -> str:
    validator = error.GetValidator()
    name = validator.GetMetadata().name if validator else error.GetName()
    sites = [_site(s) for s in error.GetSites()]
    where = f" [{', '.join(s for s in sites if s)}]" if any(sites) else ""
    return f"{name}: {error.GetMessage()}{where}"


def _site(site) -> str:
    if site.IsProperty():
        return str(site.GetProperty().GetPath())
    if site.IsPrim():
        return str(site.GetPrim().GetPath())
    layer = site.GetLayer()
    return layer.identifier if layer else ""
