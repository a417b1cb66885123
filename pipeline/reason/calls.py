"""One call to a reasoner and what came back.

Every call names its task, fills that task's prompt template with `variables`, attaches
images and expects an answer validating as `schema`. `context` carries robot-observable
measurements (3D posture, head observation, facial motion, visibility) that an offline
reasoner reasons from; it is never sent to a server, and holds nothing the pipeline may not
read.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from pydantic import BaseModel

# describe: call 1 (behaviour); propose: call 2 (local and remote activities);
# describe_propose: ReaSoN w/o BD's single call; solve: call 3 (remote target);
# relate: CGH's one call per frame over co-occurring node pairs; query: scene understanding.
Task = Literal["describe", "propose", "describe_propose", "solve", "relate", "query"]


@dataclass(frozen=True)
class ReasonerCall:
    task: Task
    schema: type[BaseModel]
    variables: dict[str, str] = field(default_factory=dict)
    images: Sequence[bytes] = ()  # encoded PNG or JPEG
    context: Any = None  # for offline reasoners only; never serialised into a prompt


@dataclass
class CallOutcome:
    """A call's result; `value` is None when the call failed after its retries."""

    value: BaseModel | None
    error: str | None = None
    latency_s: float = 0.0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    attempts: int = 1
    cached: bool = False

    @property
    def ok(self) -> bool:
        return self.value is not None


class Reasoner(ABC):
    """A back end; `call` must be safe to use from several threads at once."""

    name: str = ""
    model: str = ""
    # Whether answers depend on `ReasonerCall.context` (the fused people, known only once every
    # frame is perceived). A reasoner that reads only prompts and images starts on a frame as
    # soon as that frame is perceived, overlapping the model's latency with our own work.
    uses_context: bool = False
    # Whether a call waits on something outside this process (a server). Only then do several
    # frames in flight help; a reasoner computing in-process runs one frame at a time, since
    # threads would only take turns at the interpreter.
    waits_on_io: bool = True

    @abstractmethod
    def call(self, call: ReasonerCall) -> CallOutcome: ...

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release connections; the default holds none."""
