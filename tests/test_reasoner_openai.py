"""The `openai` reasoner against a local Chat Completions server (tests/chat_server.py)."""

from __future__ import annotations

import base64
import json
import socket
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from chat_server import (
    ChatServer,
    answer,
    image_urls,
    minimal_instance,
    rate_limited,
    reject_any_format,
    reject_json_schema,
    schema_answer,
    server_error,
    text,
)
from pydantic import BaseModel

from pipeline.config import ReasonerConfig
from pipeline.models import ReasonerCall, make_reasoner
from pipeline.models.cache import RunCache
from pipeline.models.json_schema import drop_optional_nulls, strict_schema
from pipeline.models.openai_backend import extract_json, is_reasoning_model, parse_retry_after
from pipeline.models.prompts import TASK_VARIABLES, load_prompts
from pipeline.reason import answers as S
from s3dsg.errors import InputError

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(64))
JPEG = b"\xff\xd8\xff\xe0" + b"jpeg-ish payload"
DESCRIPTION = {
    "person": 1, "posture": "upright", "gaze": "toward the tv", "physical_state": "sitting",
    "social_attributes": ["relaxed"], "summary": "Person 1 watches television.",
}  # fmt: skip
DESCRIPTIONS = {"people": [DESCRIPTION]}
CHOICE = {"target": "tv_3", "phrase": "watching", "reason": "The tv is straight ahead."}
SOLVE_VARS = {"person": "person_1", "phrase": "watching", "description": json.dumps(DESCRIPTION),
              "partial_graph": "[]", "glossary": "{}"}  # fmt: skip


def describe(people: str = "1", images=(PNG,)) -> ReasonerCall:
    return ReasonerCall(task="describe", schema=S.Descriptions, variables={"people": people}, images=images)


def solve() -> ReasonerCall:
    return ReasonerCall(task="solve", schema=S.SolverChoice, variables=SOLVE_VARS)


@pytest.fixture
def server():
    with ChatServer() as running:
        yield running


def reasoner(url: str, cache_dir: Path | None = None, **overrides):
    options = dict(name="openai", model="test-model", base_url=url, max_retries=2, timeout_s=5.0,
                   backoff_s=0.01, backoff_max_s=0.05)  # fmt: skip
    options.update(overrides)
    return make_reasoner("openai", config=ReasonerConfig(**options), cache_dir=cache_dir)


# -- answers ------------------------------------------------------------------------------------


def test_schema_valid_answer_with_image_tokens_and_strict_format(server):
    server.push(answer(DESCRIPTIONS, usage=(120, 30)))
    outcome = reasoner(server.url).call(describe("1, 2"))
    assert outcome.ok and outcome.error is None
    assert outcome.value == S.Descriptions.model_validate(DESCRIPTIONS)
    assert (outcome.prompt_tokens, outcome.completion_tokens, outcome.attempts) == (120, 30, 1)
    assert outcome.latency_s > 0 and not outcome.cached
    body = server.bodies()[0]
    assert server.requests[0]["path"] == "/v1/chat/completions"
    assert body["model"] == "test-model"
    assert body["response_format"] == {
        "type": "json_schema",
        "json_schema": {"name": "Descriptions", "schema": strict_schema(S.Descriptions), "strict": True},
    }
    system, user = body["messages"]
    assert system["role"] == "system" and "Activity Descriptor" in system["content"]
    assert user["content"][0] == {
        "type": "text",
        "text": load_prompts()["describe"].render({"people": "1, 2"})[1],
    }
    assert "1, 2" in user["content"][0]["text"]
    (url,) = image_urls(body)
    assert url.startswith("data:image/png;base64,")
    assert base64.b64decode(url.split(",", 1)[1]) == PNG


def test_images_in_order_with_their_types(server):
    server.push(answer(DESCRIPTIONS))
    reasoner(server.url).call(describe(images=(JPEG, PNG)))
    urls = image_urls(server.bodies()[0])
    assert [u.split(";")[0] for u in urls] == ["data:image/jpeg", "data:image/png"]
    assert base64.b64decode(urls[0].split(",", 1)[1]) == JPEG


def test_unknown_image_type_is_refused(server):
    with pytest.raises(ValueError, match="neither PNG nor JPEG"):
        reasoner(server.url).call(describe(images=(b"BM not a png",)))
    assert server.calls == 0


def test_invalid_json_then_valid_retries_with_the_error_shown(server):
    server.push(text("Sure! Here you go: {not json"), answer(DESCRIPTIONS))
    outcome = reasoner(server.url).call(describe())
    assert outcome.ok and outcome.attempts == 2
    assert (outcome.prompt_tokens, outcome.completion_tokens) == (22, 14)  # both attempts count
    retry = server.bodies()[1]["messages"]
    assert retry[2] == {"role": "assistant", "content": "Sure! Here you go: {not json"}
    assert retry[3]["role"] == "user" and "not JSON" in retry[3]["content"]


def test_answer_failing_the_schema_then_valid(server):
    wrong = {"people": [{**DESCRIPTION, "person": "one"}]}
    server.push(answer(wrong), answer(DESCRIPTIONS))
    outcome = reasoner(server.url).call(describe())
    assert outcome.ok and outcome.attempts == 2
    assert "people.0.person" in server.bodies()[1]["messages"][3]["content"]


def test_invalid_output_retries_stop_and_the_call_fails(server):
    server.default = lambda body: text("[]")
    outcome = reasoner(server.url, max_retries=3).call(describe())
    assert not outcome.ok and outcome.value is None
    assert outcome.attempts == 4 and server.calls == 4
    assert "invalid answer" in outcome.error and "after 4 attempts" in outcome.error


def test_rate_limit_honours_retry_after_then_succeeds(server):
    server.push(rate_limited(retry_after="1"), answer(CHOICE))
    slept = []
    r = reasoner(server.url, backoff_s=0.0, backoff_max_s=0.0)
    r._sleep = lambda s: (slept.append(s), time.sleep(s))
    start = time.perf_counter()
    outcome = r.call(solve())
    assert outcome.ok and outcome.attempts == 2
    assert slept == [1.0]
    assert time.perf_counter() - start >= 0.95


def test_server_error_then_success_backs_off_with_seeded_jitter(server):
    server.push(server_error(500), server_error(503), answer(CHOICE))
    slept = []
    r = reasoner(server.url, backoff_s=0.02, backoff_max_s=1.0)
    r._sleep = slept.append
    outcome = r.call(solve())
    assert outcome.ok and outcome.attempts == 3
    assert 0.01 <= slept[0] <= 0.02 and 0.02 <= slept[1] <= 0.04  # [d/2, d], d doubling
    again = reasoner(server.url, backoff_s=0.02, backoff_max_s=1.0)
    again._sleep = (replay := []).append
    server.push(server_error(500), server_error(500), answer(CHOICE))
    again.call(solve())
    assert replay == slept  # same seed, same waits


def test_timeout_retries_stop_after_max_retries(server):
    server.default = lambda body: answer(CHOICE, delay_s=1.0)
    start = time.perf_counter()
    outcome = reasoner(server.url, timeout_s=0.2, max_retries=2).call(solve())
    assert not outcome.ok
    assert outcome.attempts == 3 and server.calls == 3
    assert "no answer within 0.2 s" in outcome.error
    assert time.perf_counter() - start < 2.0


def test_other_client_errors_fail_without_retry_and_auth_errors_stop_the_run(server):
    server.push(_status(422))
    outcome = reasoner(server.url).call(solve())
    assert not outcome.ok and outcome.attempts == 1 and "HTTP 422" in outcome.error
    server.push(_status(401))
    with pytest.raises(InputError, match="refused the key in OPENAI_API_KEY"):
        reasoner(server.url).call(solve())


def _status(code: int):
    from chat_server import Reply

    return Reply(status=code, body={"error": {"message": f"status {code}", "type": "x", "param": None}})


# -- structured-output fallback -----------------------------------------------------------------


def test_json_schema_rejected_falls_back_to_json_mode_with_validation(server):
    server.push(reject_json_schema(), answer(CHOICE), text("```json\n" + json.dumps(CHOICE) + "\n```"))
    r = reasoner(server.url)
    outcome = r.call(solve())
    assert outcome.ok and outcome.value == S.SolverChoice.model_validate(CHOICE)
    first, second = server.bodies()
    assert first["response_format"]["type"] == "json_schema"
    assert second["response_format"] == {"type": "json_object"}
    assert "JSON schema" in second["messages"][0]["content"]  # the schema moves into the prompt
    assert r.response_format == "json_object"
    assert r.call(solve()).ok  # fenced JSON is read too; no json_schema tried again
    assert server.bodies()[2]["response_format"] == {"type": "json_object"}


def test_json_mode_rejected_too_sends_no_response_format(server):
    server.push(reject_json_schema(), reject_any_format(), answer(CHOICE))
    r = reasoner(server.url, max_retries=0)  # the fallbacks are not retries
    outcome = r.call(solve())
    assert outcome.ok and r.response_format == "none"
    assert "response_format" not in server.bodies()[2]


# -- the cache ----------------------------------------------------------------------------------


def test_second_run_with_the_same_cache_makes_no_calls(server, tmp_path):
    server.default = schema_answer()
    calls = [describe("1"), describe("1, 2"), solve(), describe("1", images=(JPEG,))]
    first = [reasoner(server.url, tmp_path / "cache").call(c) for c in calls]
    assert all(o.ok and not o.cached for o in first) and server.calls == 4
    second = [reasoner(server.url, tmp_path / "cache").call(c) for c in calls]
    assert server.calls == 4
    assert all(o.cached and o.latency_s == 0 and o.attempts == 0 for o in second)
    assert [o.value for o in second] == [o.value for o in first]
    other_model = reasoner(server.url, tmp_path / "cache", model="other").call(calls[0])
    assert not other_model.cached and server.calls == 5


def test_interrupted_run_keeps_finished_answers_and_asks_again_for_the_rest(server, tmp_path):
    cache = tmp_path / "cache"
    server.push(answer(CHOICE))
    assert reasoner(server.url, cache).call(solve()).ok
    server.default = lambda body: server_error(500)  # the next call fails: nothing is stored
    assert not reasoner(server.url, cache, max_retries=0).call(describe()).ok
    entries = list(cache.rglob("*.json"))
    assert len(entries) == 1 and not list(cache.rglob("*.tmp"))
    entries[0].write_text("{ half a fi")  # a damaged entry is asked again, not trusted
    server.default = schema_answer()
    again = reasoner(server.url, cache)
    assert not again.call(solve()).cached and again.call(solve()).cached
    stored = RunCache(cache).get(entries[0].stem)
    assert stored is not None and stored.task == "solve" and stored.prompt_tokens == 11


# -- keys, servers, models ----------------------------------------------------------------------


def test_missing_key_names_the_variable_but_a_local_server_needs_none(server, monkeypatch):
    monkeypatch.delenv("S3DSG_TEST_KEY", raising=False)
    with pytest.raises(InputError, match="S3DSG_TEST_KEY"):
        reasoner("https://api.example.com/v1", api_key_env="S3DSG_TEST_KEY")
    server.push(answer(CHOICE), answer(CHOICE))
    assert reasoner(server.url, api_key_env="S3DSG_TEST_KEY").call(solve()).ok
    assert server.requests[0]["headers"]["authorization"] == "Bearer local-server"
    monkeypatch.setenv("S3DSG_TEST_KEY", "sk-secret")
    reasoner(server.url, api_key_env="S3DSG_TEST_KEY").call(solve())
    assert server.requests[1]["headers"]["authorization"] == "Bearer sk-secret"


def test_unreachable_server_is_an_input_error():
    with socket.socket() as sock:  # a port nobody listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    url = f"http://127.0.0.1:{port}/v1"
    with pytest.raises(InputError, match=f"cannot reach the model server at {url}"):
        reasoner(url).call(solve())


def test_model_is_required():
    with pytest.raises(InputError, match="--model"):
        reasoner("http://127.0.0.1:9/v1", model="")


def test_gpt5_gets_no_temperature_or_max_tokens(server):
    server.default = schema_answer()
    reasoner(server.url, model="gpt-5-mini", temperature=0.2).call(solve())
    reasoner(server.url, model="gpt-5", temperature=0.2, max_completion_tokens=800,
             reasoning_effort="low").call(solve())  # fmt: skip
    reasoner(server.url, model="qwen3-vl:8b", temperature=0.0, max_completion_tokens=800).call(solve())
    plain, configured, local = server.bodies()
    assert not {"temperature", "max_tokens", "max_completion_tokens", "reasoning_effort"} & set(plain)
    assert configured["max_completion_tokens"] == 800 and configured["reasoning_effort"] == "low"
    assert "temperature" not in configured and "max_tokens" not in configured
    assert local["temperature"] == 0.0 and local["max_tokens"] == 800
    assert is_reasoning_model("openai/gpt-5-nano") and not is_reasoning_model("qwen3-vl")


# -- concurrency --------------------------------------------------------------------------------


def test_concurrency_bounds_calls_in_flight_and_overlaps_them(server):
    server.default = schema_answer(delay_s=0.3)
    r = reasoner(server.url, concurrency=4)
    n = 12
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=n) as pool:
        outcomes = list(pool.map(r.call, [solve() for _ in range(n)]))
    elapsed = time.perf_counter() - start
    assert all(o.ok for o in outcomes)
    assert server.max_in_flight == 4
    # At least the 4-way time, and under what 2-way overlap would take: a loaded machine's thread
    # start-up fits in the margin, serial or half-parallel calls do not.
    assert n / 4 * 0.3 * 0.95 <= elapsed < n / 2 * 0.3, elapsed
    assert r.counts["requests"] == n and r.counts["prompt_tokens"] == 11 * n


# -- schemas and prompts ------------------------------------------------------------------------


def _walk(node):
    if isinstance(node, dict):
        yield node
        for value in node.values():
            yield from _walk(value)
    elif isinstance(node, list):
        for value in node:
            yield from _walk(value)


@pytest.mark.parametrize("model", [S.Descriptions, S.Proposals, S.DescribedProposals, S.SolverChoice,
                                   S.PairRelations, S.QueryAnswer])  # fmt: skip
def test_answer_schemas_are_strict(model):
    schema = strict_schema(model)
    for node in _walk(schema):
        assert "$ref" not in node and "default" not in node
        if node.get("type") == "object":
            assert node["additionalProperties"] is False
            assert node["required"] == list(node["properties"])
    assert model.model_validate(minimal_instance(schema))  # the test server's answers validate


def test_optional_fields_become_nullable_and_nulls_are_dropped_again():
    class Leaf(BaseModel):
        name: str
        note: str = "none"

    class Tree(BaseModel):
        leaves: list[Leaf] = []
        maybe: int | None = None
        child: Tree | None = None

    schema = strict_schema(Tree)
    assert schema["properties"]["leaves"]["anyOf"][1] == {"type": "null"}
    assert schema["properties"]["maybe"]["anyOf"] == [{"type": "integer"}, {"type": "null"}]
    assert schema["$defs"]["Tree"]["additionalProperties"] is False  # recursion kept as a $ref
    leaf = schema["properties"]["leaves"]["anyOf"][0]["items"]
    assert leaf["required"] == ["name", "note"] and leaf["properties"]["note"]["anyOf"][1] == {"type": "null"}
    data = {"leaves": [{"name": "a", "note": None}], "maybe": None, "child": {"leaves": None, "maybe": 3,
                                                                           "child": None}}  # fmt: skip
    tree = Tree.model_validate(drop_optional_nulls(data, Tree))
    assert tree.leaves[0].note == "none" and tree.maybe is None and tree.child.leaves == []


def test_shipped_prompts_fill_every_task_and_a_user_folder_overrides_one(tmp_path):
    shipped = load_prompts()
    assert set(shipped) == set(TASK_VARIABLES)
    for task, names in TASK_VARIABLES.items():
        system, user = shipped[task].render({n: f"<{n}>" for n in names})
        assert system and "$" not in user
        assert all(f"<{n}>" in system + user for n in names), task  # every variable reaches the model
    (tmp_path / "solve.md").write_text("Choose well; costs $$0.\n---user---\n$person does $phrase.\n")
    mine = load_prompts(tmp_path)
    assert mine["solve"].render(SOLVE_VARS) == ("Choose well; costs $0.", "person_1 does watching.")
    assert mine["describe"].source == shipped["describe"].source


@pytest.mark.parametrize(
    ("content", "message"),
    [("no separator here", "---user---"),
     ("sys\n---user---\nuses $nobody", r"unknown placeholder\(s\) \$nobody"),
     ("sys costs $5\n---user---\n$person", "not a placeholder")],
)  # fmt: skip
def test_malformed_user_template_names_the_file(tmp_path, content, message):
    (tmp_path / "solve.md").write_text(content)
    with pytest.raises(InputError, match=message) as err:
        load_prompts(tmp_path)
    assert "solve.md" in str(err.value)


def test_missing_prompts_folder_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="prompts folder not found"):
        load_prompts(tmp_path / "nope")


def test_helpers_read_retry_after_and_wrapped_json():
    assert parse_retry_after({"retry-after-ms": "250"}) == 0.25
    assert parse_retry_after({"retry-after": "2"}) == 2.0
    assert parse_retry_after({"retry-after": "soon"}) is None
    assert parse_retry_after({}) is None
    assert extract_json('<think>hm {"a": 0}</think>\n{"a": 1}') == {"a": 1}
    assert extract_json('Answer: {"a": [1, 2]} done') == {"a": [1, 2]}
    with pytest.raises(json.JSONDecodeError):
        extract_json("no json at all")


def test_connection_lost_after_the_first_answer_is_retried_not_fatal():
    with ChatServer(default=schema_answer()) as running:
        r = reasoner(running.url, max_retries=1)
        assert r.call(solve()).ok
    outcome = r.call(solve())  # the server is gone now
    assert not outcome.ok and outcome.attempts == 2 and "connection error" in outcome.error


def test_fallback_answers_follow_the_schema_in_the_prompt(server):
    server.push(reject_json_schema())
    server.default = schema_answer()  # reads the schema from the system prompt in JSON mode
    outcome = reasoner(server.url).call(describe())
    assert outcome.ok and outcome.value == S.Descriptions(people=[])


def test_the_key_is_never_logged(server, monkeypatch, caplog):
    import logging

    monkeypatch.setenv("S3DSG_TEST_KEY", "sk-very-secret")
    server.push(server_error(500), text("nope"), answer(CHOICE))
    with caplog.at_level(logging.DEBUG):
        assert reasoner(server.url, api_key_env="S3DSG_TEST_KEY").call(solve()).ok
    assert caplog.records and "sk-very-secret" not in caplog.text
