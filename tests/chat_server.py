"""A local OpenAI-compatible Chat Completions server for tests and benchmarks.

`ChatServer` listens on 127.0.0.1 (a free port) and answers `POST /v1/chat/completions` from
a queue of scripted `Reply`s, then from `default` (a callback from the request's JSON body to
a `Reply`) once the queue is empty. It records every request and how many were in flight at
once, and returns `usage` token counts. Use it as a context manager:

    with ChatServer(default=schema_answer(delay_s=1.0)) as server:   # every answer after 1 s
        server.push(rate_limited(retry_after="1"), answer({"x": 1}))
        ... OpenAI(base_url=server.url, ...) ...
        server.requests[0]["body"]["response_format"]

Replies: `answer(obj)`, `text(s)` (e.g. invalid JSON), `rate_limited(retry_after)`,
`server_error()`, `reject_json_schema()`, any with `delay_s`; `schema_answer()` builds the
smallest answer valid for the request's own JSON schema (or the schema in its prompt).
Delays wait on an event that `close()` sets, so shutdown never waits for a sleeping handler.
"""

from __future__ import annotations

import json
import re
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Reply:
    status: int = 200
    content: str | None = None  # the assistant message (status 200)
    body: dict[str, Any] | None = None  # the whole JSON body instead (error statuses)
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0
    usage: tuple[int, int] = (11, 7)  # prompt, completion tokens
    finish_reason: str = "stop"


def answer(obj: Any, delay_s: float = 0.0, usage: tuple[int, int] = (11, 7)) -> Reply:
    return Reply(content=json.dumps(obj), delay_s=delay_s, usage=usage)


def text(content: str, delay_s: float = 0.0) -> Reply:
    return Reply(content=content, delay_s=delay_s)


def _error(status: int, message: str, kind: str, param: str | None = None, **kw) -> Reply:
    body = {"error": {"message": message, "type": kind, "param": param, "code": None}}
    return Reply(status=status, body=body, **kw)


def rate_limited(retry_after: str | None = "1", delay_s: float = 0.0) -> Reply:
    headers = {"retry-after": retry_after} if retry_after is not None else {}
    return _error(429, "Rate limit reached; try again later.", "rate_limit_error", headers=headers,
                  delay_s=delay_s)  # fmt: skip


def server_error(status: int = 500) -> Reply:
    return _error(status, "The server had an error while processing your request.", "server_error")


def reject_json_schema() -> Reply:
    """What a server without structured outputs says to `response_format: json_schema`."""
    return _error(400, "response_format type 'json_schema' is not supported by this model",
                  "invalid_request_error", param="response_format")  # fmt: skip


def reject_any_format() -> Reply:
    return _error(400, "Unrecognized request argument supplied: response_format", "invalid_request_error",
                  param="response_format")  # fmt: skip


def minimal_instance(schema: dict[str, Any], root: dict[str, Any] | None = None) -> Any:
    """The smallest value valid for a JSON schema: empty lists, "" strings, 0, null where allowed."""
    root = root if root is not None else schema
    if "$ref" in schema:
        return minimal_instance(root["$defs"][schema["$ref"].rsplit("/", 1)[-1]], root)
    if "anyOf" in schema:
        options = schema["anyOf"]
        nulls = [o for o in options if o.get("type") == "null"]
        return None if nulls else minimal_instance(options[0], root)
    if "enum" in schema:
        return schema["enum"][0]
    kind = schema.get("type")
    if isinstance(kind, list):
        kind = "null" if "null" in kind else kind[0]
    if kind == "object":
        return {name: minimal_instance(sub, root) for name, sub in schema.get("properties", {}).items()}
    if kind == "array":
        return [minimal_instance(schema["items"], root) for _ in range(schema.get("minItems", 0))]
    return {"string": "", "integer": 0, "number": 0.0, "boolean": False, "null": None}[kind]


def request_schema(body: dict[str, Any]) -> dict[str, Any] | None:
    """The JSON schema a request asks for: its response_format's, else the one in its system prompt."""
    fmt = body.get("response_format") or {}
    if fmt.get("type") == "json_schema":
        return fmt["json_schema"]["schema"]
    system = next((m["content"] for m in body.get("messages", []) if m.get("role") == "system"), "")
    found = re.search(r"JSON schema:\n(\{.*\})\s*$", system if isinstance(system, str) else "", re.DOTALL)
    return json.loads(found.group(1)) if found else None


def schema_answer(delay_s: float = 0.0) -> Callable[[dict[str, Any]], Reply]:
    """A `default` that answers every request with `minimal_instance` of its schema."""

    def reply(body: dict[str, Any]) -> Reply:
        schema = request_schema(body)
        if schema is None:
            return _error(400, "test server: no schema in the request", "invalid_request_error")
        return answer(minimal_instance(schema), delay_s=delay_s)

    return reply


def image_urls(body: dict[str, Any]) -> list[str]:
    """The image URLs of a request's user messages, in order."""
    urls = []
    for message in body.get("messages", []):
        content = message.get("content")
        if isinstance(content, list):
            urls += [part["image_url"]["url"] for part in content if part.get("type") == "image_url"]
    return urls


class ChatServer:
    def __init__(
        self,
        replies: list[Reply] | None = None,
        default: Callable[[dict[str, Any]], Reply] | None = None,
        model: str = "test-model",
    ):
        self.queue: deque[Reply] = deque(replies or [])
        self.default = default
        self.model = model
        self.requests: list[dict[str, Any]] = []  # {"path", "headers", "body"} in arrival order
        self.in_flight = 0
        self.max_in_flight = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._http: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    # -- life cycle -----------------------------------------------------------------------------

    def start(self) -> ChatServer:
        handler = _make_handler(self)
        self._http = ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self._http.daemon_threads = True
        self._thread = threading.Thread(target=self._http.serve_forever, kwargs={"poll_interval": 0.05},
                                        name="chat-server", daemon=True)  # fmt: skip
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()  # wake delayed handlers
        if self._http is not None:
            self._http.shutdown()
            self._http.server_close()
            self._thread.join(timeout=5)
            self._http = None

    def __enter__(self) -> ChatServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def port(self) -> int:
        return self._http.server_address[1]

    @property
    def url(self) -> str:
        """The base URL a client takes (…/v1)."""
        return f"http://127.0.0.1:{self.port}/v1"

    # -- script ---------------------------------------------------------------------------------

    def push(self, *replies: Reply) -> None:
        with self._lock:
            self.queue.extend(replies)

    @property
    def calls(self) -> int:
        with self._lock:
            return len(self.requests)

    def bodies(self) -> list[dict[str, Any]]:
        with self._lock:
            return [r["body"] for r in self.requests]

    def _next(self, body: dict[str, Any]) -> Reply:
        with self._lock:
            if self.queue:
                return self.queue.popleft()
        if self.default is not None:
            return self.default(body)
        return _error(500, "test server: no reply scripted", "server_error")

    def _record(self, path: str, headers: dict[str, str], body: Any) -> None:
        with self._lock:
            self.requests.append({"path": path, "headers": headers, "body": body})

    def _enter(self) -> None:
        with self._lock:
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)

    def _leave(self) -> None:
        with self._lock:
            self.in_flight -= 1

    def completion(self, body: dict[str, Any], reply: Reply) -> dict[str, Any]:
        prompt, completion = reply.usage
        return {
            "id": f"chatcmpl-test-{self.calls}",
            "object": "chat.completion",
            "created": 0,
            "model": body.get("model", self.model),
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": reply.content},
                    "finish_reason": reply.finish_reason,
                }
            ],
            "usage": {"prompt_tokens": prompt, "completion_tokens": completion,
                      "total_tokens": prompt + completion},
        }  # fmt: skip


def _make_handler(server: ChatServer) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.0"  # one request per connection: nothing lingers at shutdown

        def log_message(self, *args: object) -> None:  # quiet
            pass

        def do_POST(self) -> None:
            length = int(self.headers.get("content-length", 0))
            raw = self.rfile.read(length)
            try:
                body = json.loads(raw)
            except json.JSONDecodeError:
                body = None
            server._record(self.path, {k.lower(): v for k, v in self.headers.items()}, body)
            if self.path.rstrip("/") != "/v1/chat/completions" or not isinstance(body, dict):
                self._send(404, {"error": {"message": f"no route {self.path}", "type": "not_found"}}, {})
                return
            server._enter()
            try:
                reply = server._next(body)
                if reply.delay_s and server._stop.wait(reply.delay_s):
                    return  # shutting down
                payload = server.completion(body, reply) if reply.status == 200 else reply.body or {}
                self._send(reply.status, payload, reply.headers)
            finally:
                server._leave()

        def _send(self, status: int, payload: dict[str, Any], headers: dict[str, str]) -> None:
            data = json.dumps(payload).encode("utf-8")
            try:
                self.send_response(status)
                self.send_header("content-type", "application/json")
                self.send_header("content-length", str(len(data)))
                for name, value in headers.items():
                    self.send_header(name, value)
                self.end_headers()
                self.wfile.write(data)
            except (BrokenPipeError, ConnectionResetError):
                pass  # the client gave up (its timeout): nothing to tell it

    return Handler
