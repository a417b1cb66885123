"""Prompt templates: one editable file per task, with a system part and a user part.

A template file reads

    ---system---            (optional first line)
    instructions for the model ...
    ---user---
    the request, with $placeholders ...

and is filled with `string.Template` (`$name` or `${name}`; `$$` is a literal dollar), because
JSON's braces would collide with `str.format`. The shipped templates live in
`pipeline/models/prompts/`; a user's folder (`--prompts-dir`) replaces them file by file, so
editing one task's prompt needs only that file.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

from s3dsg.errors import InputError

log = logging.getLogger(__name__)

SYSTEM_MARK = "---system---"
USER_MARK = "---user---"

# The variables the orchestrator fills for each task (all strings); a template may use any of them.
TASK_VARIABLES: dict[str, tuple[str, ...]] = {
    "describe": ("people",),
    "propose": ("entities", "descriptions"),
    "describe_propose": ("people", "entities"),
    "solve": ("person", "phrase", "description", "partial_graph", "glossary"),
    "relate": ("entities", "pairs"),
    "query": ("graph", "glossary", "query"),
}


@dataclass(frozen=True)
class PromptTemplate:
    task: str
    source: str  # where it was read from, for messages
    system: Template
    user: Template

    def render(self, variables: Mapping[str, str]) -> tuple[str, str]:
        """The (system, user) texts with `variables` filled in."""
        missing = sorted(
            name for name in _identifiers(self.system) | _identifiers(self.user) if name not in variables
        )
        if missing:
            raise ValueError(f"{self.task} prompt ({self.source}) needs variable(s) {', '.join(missing)}")
        values = {name: str(value) for name, value in variables.items()}
        return self.system.substitute(values), self.user.substitute(values)


def _identifiers(template: Template) -> set[str]:
    return set(template.get_identifiers())


def parse_template(text: str, task: str, source: str) -> PromptTemplate:
    """A template from a file's text; InputError naming `source` when malformed."""
    lines = text.splitlines()
    if lines and lines[0].strip() == SYSTEM_MARK:
        lines = lines[1:]
    marks = [i for i, line in enumerate(lines) if line.strip() == USER_MARK]
    if len(marks) != 1:
        raise InputError(f"{source}: needs exactly one line '{USER_MARK}' between the system and user parts")
    system = "\n".join(lines[: marks[0]]).strip()
    user = "\n".join(lines[marks[0] + 1 :]).strip()
    if not user:
        raise InputError(f"{source}: the user part after '{USER_MARK}' is empty")
    known = set(TASK_VARIABLES[task])
    parts = (Template(system), Template(user))
    for part in parts:
        if not part.is_valid():
            raise InputError(f"{source}: a '$' that is not a placeholder (write '$$' for a dollar sign)")
        unknown = sorted(_identifiers(part) - known)
        if unknown:
            raise InputError(
                f"{source}: unknown placeholder(s) {', '.join('$' + u for u in unknown)}; "
                f"the {task} task fills {', '.join('$' + k for k in sorted(known))}"
            )
    return PromptTemplate(task=task, source=source, system=parts[0], user=parts[1])


def load_prompts(prompts_dir: Path | None = None) -> dict[str, PromptTemplate]:
    """Every task's template: from `prompts_dir` where it holds `<task>.md`, else the shipped one."""
    if prompts_dir is not None:
        prompts_dir = Path(prompts_dir)
        if not prompts_dir.is_dir():
            raise InputError(f"{prompts_dir}: prompts folder not found")
        extra = sorted(p.name for p in prompts_dir.glob("*.md") if p.stem not in TASK_VARIABLES)
        if extra:
            log.warning("%s: ignoring %s (templates are %s)", prompts_dir, ", ".join(extra),
                        ", ".join(f"{t}.md" for t in TASK_VARIABLES))  # fmt: skip
    shipped = resources.files("pipeline.models") / "prompts"
    out = {}
    for task in TASK_VARIABLES:
        name = f"{task}.md"
        own = prompts_dir / name if prompts_dir is not None else None
        if own is not None and own.is_file():
            text, source = _read(own), str(own)
        elif (shipped / name).is_file():
            text, source = (shipped / name).read_text(encoding="utf-8"), f"shipped {name}"
        else:
            where = f" in {prompts_dir} or" if prompts_dir is not None else ""
            raise InputError(f"prompt template {name} not found{where} among the shipped templates")
        out[task] = parse_template(text, task, source)
    return out


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
