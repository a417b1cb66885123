"""`openai`: any OpenAI-compatible Chat Completions server (OpenAI's GPT-5, vLLM, Ollama).

One `OpenAIReasoner` serves the whole run from many threads. For each call it fills the task's
prompt template, sends the images as base64 data URLs and asks for structured output:

- `response_format` with the answer's strict JSON schema; a server that rejects it (HTTP 400
  naming `response_format`/`json_schema`) drops the reasoner to JSON mode, and one that rejects
  that too to no `response_format` at all, with the schema written into the system prompt.
  Every answer is validated with the pydantic schema, whatever the server claims to enforce.
- Retries are ours alone (the client is built with `max_retries=0`): up to
  `config.max_retries` more attempts on 408/409/429/5xx, timeouts, dropped connections and
  answers that are not valid JSON for the schema (the error is shown to the model in the
  retried conversation). Waits double from `backoff_s` up to `backoff_max_s`, jittered by a
  seeded generator; a 429's `retry-after`/`retry-after-ms` is honoured. A call that still
  fails returns `CallOutcome(value=None, error=...)` and the run goes on.
- Errors that no retry can mend stop the run with `InputError` (the CLI prints one line and
  exits 2): no key in the environment; the key refused (401/403); the model or endpoint not
  found (404); and a server that cannot be reached at all: a connection error while this
  reasoner has not yet had a single HTTP response raises
  `InputError("cannot reach the model server at URL: ...")` at once. After the first
  response, connection errors are retried like any transient failure.
- `config.concurrency` bounds requests in flight (a semaphore held only during a request,
  not during back-off waits).
- With a cache folder, answers are stored by a hash of model, task, prompt texts, images and
  schema (see `cache.py`); a cached call makes no request and reports `cached=True`,
  `attempts=0`, latency 0 and no tokens (it cost none this run).

GPT-5 and the o-series are reasoning models: they get neither `temperature` nor `max_tokens`;
`max_completion_tokens` and `reasoning_effort` are sent only when configured. Other models get
`temperature` and `max_tokens` when configured. The key is never logged.
"""

from __future__ import annotations

import base64
import email.utils
import json
import logging
import math
import re
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
from pydantic import BaseModel, ValidationError

from pipeline.config import ReasonerConfig
from pipeline.models.cache import CacheEntry, RunCache, cache_key
from pipeline.models.json_schema import drop_optional_nulls, strict_schema
from pipeline.models.prompts import load_prompts
from pipeline.reason.calls import CallOutcome, Reasoner, ReasonerCall
from s3dsg.errors import InputError
from s3dsg.io import describe_validation_error

log = logging.getLogger(__name__)

OPENAI_URL = "https://api.openai.com/v1"
LOCAL_HOSTS = frozenset({"localhost", "127.0.0.1", "::1", "0.0.0.0"})
LOCAL_PLACEHOLDER_KEY = "local-server"  # Ollama and vLLM accept any non-empty key
FORMATS = ("json_schema", "json_object", "none")  # structured output, best first
RETRY_STATUS = frozenset({408, 409, 429})
MAX_RETRY_AFTER_S = 300.0


def is_reasoning_model(model: str) -> bool:
    """GPT-5 family and o-series names, also behind a provider prefix ("openai/gpt-5-mini")."""
    name = model.lower().rsplit("/", 1)[-1]
    return name.startswith(("gpt-5", "o1", "o3", "o4"))


def is_local(url: str) -> bool:
    return (urlparse(url).hostname or "") in LOCAL_HOSTS


def image_data_url(image: bytes) -> str:
    """A base64 data URL, its type read from the magic bytes."""
    if image.startswith(b"\x89PNG\r\n\x1a\n"):
        kind = "png"
    elif image.startswith(b"\xff\xd8\xff"):
        kind = "jpeg"
    elif image[:4] == b"RIFF" and image[8:12] == b"WEBP":
        kind = "webp"
    elif image.startswith((b"GIF87a", b"GIF89a")):
        kind = "gif"
    else:
        raise ValueError(f"image of {len(image)} bytes is neither PNG nor JPEG (magic {image[:8]!r})")
    return f"data:image/{kind};base64,{base64.b64encode(image).decode('ascii')}"


def parse_retry_after(headers: Any) -> float | None:
    """Seconds from `retry-after-ms`, `retry-after` (seconds or an HTTP date), or None."""
    if headers is None:
        return None
    for name, scale in (("retry-after-ms", 1e-3), ("retry-after", 1.0)):
        value = headers.get(name)
        if value is None:
            continue
        try:
            seconds = float(value) * scale
        except ValueError:
            try:
                when = email.utils.parsedate_to_datetime(value)
            except (TypeError, ValueError):
                continue
            seconds = when.timestamp() - time.time()
        if math.isfinite(seconds):
            return min(max(seconds, 0.0), MAX_RETRY_AFTER_S)
    return None


_THINK = re.compile(r"<think>.*?</think>", re.DOTALL)  # reasoning traces some local models emit
_FENCE = re.compile(r"^```(?:json)?\s*(.*?)\s*```$", re.DOTALL)


def extract_json(text: str) -> Any:
    """The JSON value in an answer, tolerating code fences and prose around one object."""
    text = _THINK.sub("", text).strip()
    fenced = _FENCE.match(text)
    if fenced:
        text = fenced.group(1)
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        start, end = text.find("{"), text.rfind("}")
        if 0 <= start < end:
            try:
                return json.loads(text[start : end + 1])
            except json.JSONDecodeError:
                pass
        raise


def _short(text: str, limit: int = 300) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class OpenAIReasoner(Reasoner):
    name = "openai"

    def __init__(
        self,
        config: ReasonerConfig,
        cache_dir: Path | None = None,
        *,
        rng: np.random.Generator | None = None,
        sleep: Callable[[float], None] = time.sleep,
    ):
        if not config.model:
            raise InputError("the openai reasoner needs a model name (--model), e.g. gpt-5 or qwen3-vl:8b")
        self.config = config
        self.model = config.model
        self.base_url = (config.base_url or OPENAI_URL).rstrip("/")
        self.prompts = load_prompts(Path(config.prompts_dir) if config.prompts_dir else None)
        directory = cache_dir if cache_dir is not None else config.cache_dir
        self.cache = RunCache(directory) if directory is not None else None
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._sleep = sleep
        self._lock = threading.Lock()  # guards the fields below and the generator
        self._slots = threading.BoundedSemaphore(config.concurrency)
        self._format = FORMATS[0]
        self._reached = False  # any HTTP response yet, even an error status
        self._schemas: dict[type[BaseModel], dict[str, Any]] = {}
        self.counts = {
            "requests": 0,
            "cache_hits": 0,
            "failures": 0,
            "prompt_tokens": 0,
            "completion_tokens": 0,
        }
        import openai  # heavy; imported only when this back end is chosen

        self._openai = openai
        self._client = openai.OpenAI(
            base_url=self.base_url, api_key=self._api_key(), max_retries=0, timeout=config.timeout_s
        )

    def _api_key(self) -> str:
        import os

        key = os.environ.get(self.config.api_key_env, "").strip()
        if key:
            return key
        if is_local(self.base_url):
            return LOCAL_PLACEHOLDER_KEY
        raise InputError(
            f"no API key: set the environment variable {self.config.api_key_env} "
            f"(the server at {self.base_url} needs one)"
        )

    @property
    def response_format(self) -> str:
        """The structured-output mode in use: json_schema, json_object or none."""
        return self._format

    def close(self) -> None:
        self._client.close()

    # -- one call -------------------------------------------------------------------------------

    def call(self, call: ReasonerCall) -> CallOutcome:
        system, user = self.prompts[call.task].render(call.variables)
        schema = self._strict(call.schema)
        images = [image_data_url(image) for image in call.images]
        key = cache_key(self.model, call.task, (system, user), call.images, schema)
        if self.cache is not None:
            hit = self._cached(key, call.schema)
            if hit is not None:
                return hit
        content: list[dict[str, Any]] = [{"type": "text", "text": user}]
        content += [{"type": "image_url", "image_url": {"url": url}} for url in images]
        outcome = self._ask(call, system, content, schema)
        if outcome.ok and self.cache is not None:
            self.cache.put(
                CacheEntry(
                    key=key, model=self.model, task=call.task,
                    value=outcome.value.model_dump(mode="json"),
                    prompt_tokens=outcome.prompt_tokens, completion_tokens=outcome.completion_tokens,
                )
            )  # fmt: skip
        with self._lock:
            self.counts["failures"] += not outcome.ok
        return outcome

    def _strict(self, model: type[BaseModel]) -> dict[str, Any]:
        with self._lock:
            if model not in self._schemas:
                self._schemas[model] = strict_schema(model)
            return self._schemas[model]

    def _cached(self, key: str, model: type[BaseModel]) -> CallOutcome | None:
        entry = self.cache.get(key)
        if entry is None:
            return None
        try:
            value = model.model_validate(entry.value)
        except ValidationError:
            return None  # the schema's code changed under the same JSON schema; ask again
        with self._lock:
            self.counts["cache_hits"] += 1
        return CallOutcome(value=value, attempts=0, cached=True)

    def _ask(
        self, call: ReasonerCall, system: str, content: list[dict[str, Any]], schema: dict[str, Any]
    ) -> CallOutcome:
        openai = self._openai
        start = time.perf_counter()
        outcome = CallOutcome(value=None, attempts=0)
        repair: list[dict[str, Any]] = []  # the last invalid answer and our complaint about it
        failures = 0  # attempts that count against max_retries
        while True:
            mode = self._format
            request = self._request(call.schema.__name__, system, content, repair, schema, mode)
            outcome.attempts += 1
            wait = None
            try:
                with self._slots:
                    response = self._client.chat.completions.create(**request)
            except openai.APIStatusError as exc:
                self._got_response()
                message = _short(getattr(exc, "message", "") or exc)
                if exc.status_code == 400 and self._rejects_format(exc, mode):
                    continue  # the same attempt again in the next mode; not a failure
                if exc.status_code in (401, 403):
                    raise InputError(
                        f"the model server at {self.base_url} refused the key in "
                        f"{self.config.api_key_env} (HTTP {exc.status_code}): {message}"
                    ) from None
                if exc.status_code == 404:
                    raise InputError(
                        f"the model server at {self.base_url} has no model {self.model!r} "
                        f"or no chat completions endpoint (HTTP 404): {message}"
                    ) from None
                error = f"HTTP {exc.status_code}: {message}"
                if exc.status_code not in RETRY_STATUS and exc.status_code < 500:
                    return self._failed(outcome, error, start)  # a bad request stays bad
                wait = parse_retry_after(exc.response.headers)
            except openai.APITimeoutError:
                error = f"no answer within {self.config.timeout_s:g} s"
            except openai.APIConnectionError as exc:
                cause = _short(exc.__cause__ or exc)
                if not self._reached:
                    raise InputError(f"cannot reach the model server at {self.base_url}: {cause}") from None
                error = f"connection error: {cause}"
            else:
                self._got_response()
                self._add_usage(outcome, response)
                value, problem, text = self._parse(response, call.schema)
                if value is not None:
                    outcome.value = value
                    outcome.error = None
                    outcome.latency_s = time.perf_counter() - start
                    return outcome
                error = f"invalid answer: {problem}"
                repair = [
                    {"role": "assistant", "content": text},
                    {"role": "user", "content": f"That answer was not valid: {problem}. Answer again "
                                                "with one JSON object that follows the schema."},
                ]  # fmt: skip
            failures += 1
            outcome.error = error
            if failures > self.config.max_retries:
                return self._failed(outcome, error, start)
            log.info("%s call, attempt %d failed (%s); retrying", call.task, outcome.attempts, error)
            self._sleep(wait if wait is not None else self._backoff(failures))

    def _request(
        self,
        name: str,
        system: str,
        content: list[dict[str, Any]],
        repair: list[dict[str, Any]],
        schema: dict[str, Any],
        mode: str,
    ) -> dict[str, Any]:
        if mode != "json_schema":  # the server will not hold the model to the schema: tell it
            system += (
                "\n\nAnswer with a single JSON object, no prose and no code fences, that follows "
                f"this JSON schema:\n{json.dumps(schema, separators=(',', ':'))}"
            )
        messages = [{"role": "system", "content": system}, {"role": "user", "content": content}, *repair]
        request: dict[str, Any] = {"model": self.model, "messages": messages}
        if mode == "json_schema":
            request["response_format"] = {
                "type": "json_schema",
                "json_schema": {"name": name, "schema": schema, "strict": True},
            }
        elif mode == "json_object":
            request["response_format"] = {"type": "json_object"}
        cfg = self.config
        if is_reasoning_model(self.model):
            if cfg.max_completion_tokens is not None:
                request["max_completion_tokens"] = cfg.max_completion_tokens
        else:
            if cfg.temperature is not None:
                request["temperature"] = cfg.temperature
            if cfg.max_completion_tokens is not None:
                request["max_tokens"] = cfg.max_completion_tokens  # what Ollama and older vLLM read
        if cfg.reasoning_effort is not None:
            request["reasoning_effort"] = cfg.reasoning_effort
        with self._lock:
            self.counts["requests"] += 1
        return request

    def _rejects_format(self, exc: Any, mode: str) -> bool:
        """A 400 about structured output: step down to the next mode (shared by all threads)."""
        text = f"{getattr(exc, 'message', '')} {json.dumps(exc.body, default=str)}".lower()
        if mode == "none" or not ("response_format" in text or "json_schema" in text):
            return False
        with self._lock:
            if self._format == mode:
                self._format = FORMATS[FORMATS.index(mode) + 1]
                log.warning("%s rejected response_format %s (%s); using %s and validating every answer",
                            self.base_url, mode, _short(text, 200), self._format)  # fmt: skip
        return True

    def _parse(self, response: Any, model: type[BaseModel]) -> tuple[BaseModel | None, str, str]:
        """(value, problem, raw text): value None with the problem when the answer is unusable."""
        if not getattr(response, "choices", None):
            return None, "the response has no choices", ""
        choice = response.choices[0]
        message = choice.message
        text = message.content or ""
        refusal = getattr(message, "refusal", None)
        if refusal:
            return None, f"the model refused: {_short(refusal)}", text
        try:
            data = extract_json(text)
        except json.JSONDecodeError as exc:
            cut = " (cut off at the token limit)" if choice.finish_reason == "length" else ""
            return None, f"not JSON{cut}: {exc.msg} at character {exc.pos}", text
        try:
            return model.model_validate(drop_optional_nulls(data, model)), "", text
        except ValidationError as exc:
            return None, f"does not follow the schema: {describe_validation_error(exc)}", text

    def _add_usage(self, outcome: CallOutcome, response: Any) -> None:
        usage = getattr(response, "usage", None)
        prompt = int(getattr(usage, "prompt_tokens", 0) or 0)
        completion = int(getattr(usage, "completion_tokens", 0) or 0)
        outcome.prompt_tokens += prompt
        outcome.completion_tokens += completion
        with self._lock:
            self.counts["prompt_tokens"] += prompt
            self.counts["completion_tokens"] += completion

    def _got_response(self) -> None:
        self._reached = True  # a plain bool store; no lock needed

    def _backoff(self, failures: int) -> float:
        """Exponential back-off with jitter: uniform in [d/2, d], d = backoff_s * 2^(failures-1)."""
        cfg = self.config
        ceiling = min(cfg.backoff_max_s, cfg.backoff_s * 2.0 ** (failures - 1))
        with self._lock:
            draw = float(self._rng.random())
        return ceiling * (0.5 + 0.5 * draw)

    def _failed(self, outcome: CallOutcome, error: str, start: float) -> CallOutcome:
        outcome.value = None
        outcome.error = f"{error} (after {outcome.attempts} attempt{'s' * (outcome.attempts != 1)})"
        outcome.latency_s = time.perf_counter() - start
        log.warning("reasoner call failed: %s", outcome.error)
        return outcome
