"""The model back ends (reasoners) that answer ReaSoN's calls, one interface (`REASONERS`); the
method's own submodules, and the interface these implement, are `pipeline.reason`.

`openai` speaks to any OpenAI-compatible Chat Completions server (GPT-5, vLLM or Ollama
serving Qwen3-VL); `cues` is an offline, deterministic stand-in that plays the same roles
from what a robot observes.
"""

from __future__ import annotations

from pipeline.reason.calls import CallOutcome, Reasoner, ReasonerCall, Task

REASONERS: dict[str, str] = {
    "cues": "pipeline.models.cues:CuesReasoner",
    "openai": "pipeline.models.openai_backend:OpenAIReasoner",
}


def make_reasoner(name: str, **options) -> Reasoner:
    from pipeline.registry import load_backend

    return load_backend(REASONERS, name, "reasoner")(**options)


__all__ = ["REASONERS", "CallOutcome", "Reasoner", "ReasonerCall", "Task", "make_reasoner"]
