"""Secrets in every form, in every output: URL userinfo, keys with and without their provider
prefix, key-named query parameters; in run logs, attempts.json, configs, cache specs, messages
and logs (issue 20, item 9).

The end-to-end tests run over a loopback OpenAI-compatible server with an ``api_base`` holding
a password and a query key and a fake key in an environment variable, let the server echo the
key without its prefix, then grep every file written and everything printed.
"""

from __future__ import annotations

import base64
import json
import logging
from pathlib import Path
from urllib.parse import quote

import pytest
from loopback_llm import LoopbackLLM, Reply, loopback_llm_fixture, loopback_server_fixture
from sweeps import make_manifest

import prompt2craft as p2c
from prompt2craft.cli import main
from prompt2craft.errors import LLMAuthenticationError, LLMError
from prompt2craft.evaluation.runlog import read_records
from prompt2craft.evaluation.sweep import sweep
from prompt2craft.llm.redact import (
    REDACTED,
    public_spec,
    redact,
    redact_data,
    remember_secret,
    secret_forms,
)
from prompt2craft.pipeline.cache import CachedBackend

__all__ = ["loopback_llm_fixture", "loopback_server_fixture"]  # the fixtures, used by name

PREFIX = "sk-proj-"
BODY = "Zq8vT3LmW9xR2kP7nB4cYh6"
KEY = PREFIX + BODY  # fake: never a real key
PASSWORD = "Pw0rd-userinfo-5ecret"
QUERY_KEY = "QueryKey7788abcdXYZ"
FRAGMENTS = (KEY, BODY, "proj-" + BODY, PASSWORD, QUERY_KEY, quote(PASSWORD, safe=""))
"""No output may hold any of these."""


@pytest.fixture(autouse=True)
def _fake_key(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")
    monkeypatch.setenv("P2C_REDACTION_TEST_KEY", KEY)


def secret_base(server: LoopbackLLM) -> str:
    """The server's URL with a user and password and a key in its query."""
    return server.url.replace("http://", f"http://alice:{PASSWORD}@") + f"?api_key={QUERY_KEY}"


def spec(backend_class: type, server: LoopbackLLM, **options: object) -> dict[str, object]:
    return {
        "type": backend_class._type,  # type: ignore[attr-defined]
        "model": "openai/loopback-model",
        "api_base": secret_base(server),
        "api_key_env": "P2C_REDACTION_TEST_KEY",
        "backoff_s": 0.01,
        "max_retries": 1,
        **options,
    }


def valid(category: str) -> str:
    return f"Here it is:\n```json\n{p2c.get_category(category).template_json()}\n```"


def leaks(text: str) -> list[str]:
    return [fragment for fragment in FRAGMENTS if fragment in text]


def assert_no_file_leaks(folder: Path) -> int:
    """Every file under ``folder`` holds no secret fragment; how many files were read."""
    count = 0
    for file in sorted(folder.rglob("*")):
        if file.is_file():
            count += 1
            data = file.read_bytes().decode("utf-8", "replace")
            assert not leaks(data), (file, leaks(data))
    return count


# ----------------------------------------------------------------------------- unit: redact


def test_userinfo_is_redacted_and_the_host_and_path_kept() -> None:
    assert redact("https://user:pass@host/v1") == "https://***@host/v1"
    assert redact("http://tok_abcdefgh12@h:8000/v1/x") == "http://***@h:8000/v1/x"
    assert redact("see 'https://u:p%40ss@host.example/v1'.") == "see 'https://***@host.example/v1'."
    # no userinfo: unchanged (a port, an @ in a path or a query is not userinfo)
    for text in ("http://127.0.0.1:8000/v1", "https://host/v1/a@b", "https://h/?to=a@b"):
        assert redact(text) == text


def test_a_password_seen_in_a_url_is_hidden_alone_later() -> None:
    redact("https://bob:learned-pass-123@host/v1")
    assert redact("the server said learned-pass-123") == "the server said ***"


@pytest.mark.parametrize(
    "name", ["api_key", "key", "token", "access_token", "sig", "apikey", "API_KEY", "signature"]
)
def test_key_named_query_parameters_are_redacted(name: str) -> None:
    text = redact(f"https://host/v1?model=m&{name}=v4lue-of-it99&x=1")
    assert text == f"https://host/v1?model=m&{name}=***&x=1"


def test_url_encoded_urls_and_keys_are_redacted() -> None:
    encoded = quote("https://user:encPassw0rd9@host/v1?key=encQueryKey42", safe="")
    text = redact(f"redirect={encoded}")
    assert "encPassw0rd9" not in text and "encQueryKey42" not in text, text
    assert "host%2Fv1" in text
    remember_secret("sk-abc/def+ghi=jkl/mno")
    assert redact(quote("sk-abc/def+ghi=jkl/mno", safe=""), patterns=False) == REDACTED


def test_a_key_without_its_provider_prefix_is_redacted() -> None:
    remember_secret("sk-ant-api03-Unprefixed7Secret9")
    for echoed in (
        "Unprefixed7Secret9",
        "api03-Unprefixed7Secret9",
        "ant-api03-Unprefixed7Secret9",
    ):
        assert redact(f"bad key {echoed}!", patterns=False) == f"bad key {REDACTED}!"
    assert {"Unprefixed7Secret9", "sk-ant-api03-Unprefixed7Secret9"} <= secret_forms(
        "sk-ant-api03-Unprefixed7Secret9"
    )
    assert "Secret9" not in secret_forms("sk-ant-api03-Unprefixed7Secret9")  # too short a part


def test_the_value_of_api_key_env_and_provider_variables_is_redacted(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert redact(f"echo {BODY}", patterns=False) == "echo ***"  # P2C_..._KEY: named like a key
    monkeypatch.setenv("OPENAI_API_KEY", "sk-openai-Variable123")
    monkeypatch.setenv("MY_SERVER", "NotNamedLikeAKey-4711")
    text = redact("a Variable123 b NotNamedLikeAKey-4711", patterns=False)
    assert text == "a *** b NotNamedLikeAKey-4711"
    # a variable named by api_key_env is remembered when a spec naming it is made public
    monkeypatch.setenv("ODD_NAME", "odd-name-value-0815")
    public_spec({"type": "litellm.v1", "api_key_env": "ODD_NAME"})
    assert redact("odd-name-value-0815 name-value-0815", patterns=False) == "*** ***"


def test_keys_inside_json_several_keys_and_escapes() -> None:
    remember_secret("sk-json-Inside0fJson77")
    body = json.dumps(
        {
            "error": {"message": "Incorrect API key: sk-json-Inside0fJson77", "code": 401},
            "api_key": "plainvalue12345",
            "headers": {"Authorization": "Bearer tok.en-123", "x-api-key": "xk-9876543210"},
            "echo": "Inside0fJson77 and sk-other-Another0ne99",
        }
    )
    text = redact(body)
    assert json.loads(text)["error"]["code"] == 401  # still JSON
    for secret in (
        "Inside0fJson77",
        "plainvalue12345",
        "tok.en-123",
        "xk-9876543210",
        "Another0ne99",
    ):
        assert secret not in text, text
    nested = redact(json.dumps({"body": body}))  # JSON in a JSON string: escaped quotes
    assert json.loads(json.loads(nested)["body"])["error"]["code"] == 401
    for secret in ("Inside0fJson77", "plainvalue12345", "tok.en-123", "Another0ne99"):
        assert secret not in nested, nested


def test_answers_keep_key_shaped_text_but_not_known_keys() -> None:
    remember_secret("sk-known-Answer0Key55")
    assert (
        redact("sk-answer ?key=x https://u:p@h", patterns=False) == "sk-answer ?key=x https://u:p@h"
    )
    data = {"text": "sk-answer Answer0Key55", "note": "sk-shaped-1234", "n": 3, "t": (1, "x")}
    assert redact_data(data, answers=("text",)) == {
        "text": "sk-answer ***",
        "note": "***",
        "n": 3,
        "t": (1, "x"),
    }


def test_public_spec_drops_secret_options_and_redacts_urls() -> None:
    given = {
        "type": "litellm.v1",
        "model": "openai/m",
        "api_base": "https://user:specPassw0rd@host/v1?token=specTok3n99",
        "api_key": "sk-given-1234567",
        "params": {"extra_headers": {"Authorization": "Bearer abcdefgh"}, "top_p": 0.9},
    }
    assert public_spec(given) == {
        "type": "litellm.v1",
        "model": "openai/m",
        "api_base": "https://***@host/v1?token=***",
        "params": {"extra_headers": {}, "top_p": 0.9},
    }


def test_the_log_filter_redacts_every_form() -> None:
    from prompt2craft.llm.redact import REDACTING_FILTER

    record = logging.LogRecord(
        "httpx",
        logging.INFO,
        __file__,
        1,
        "POST %s",
        (f"https://a:{PASSWORD}@h/v1?sig=s1gnature9",),
        None,
    )
    assert REDACTING_FILTER.filter(record)
    assert record.getMessage() == "POST https://***@h/v1?sig=***"


# ----------------------------------------------------------------------------- outputs


def test_configs_cache_specs_and_round_trip_hold_no_secret(
    backend_class: type, loopback_llm: LoopbackLLM, tmp_path: Path
) -> None:
    pipe = p2c.Pipeline(spec(backend_class, loopback_llm), cache=tmp_path / "cache")
    config = pipe.to_config()
    shown = json.dumps(config)
    assert not leaks(shown), shown
    base = config["backend"]["api_base"]
    assert base == loopback_llm.url.replace("http://", "http://***@") + "?api_key=***"
    pipe.save_config(tmp_path / "pipe.toml")
    again = p2c.Pipeline.from_config(tmp_path / "pipe.toml")  # non-secret fields round-trip
    assert again.to_config() == {**config, "cache": str(tmp_path / "cache")}
    restored = again.replace(api_base=secret_base(loopback_llm))  # the secret given again
    assert restored.llm.backend.api_base == secret_base(loopback_llm)  # type: ignore[attr-defined]
    assert restored.to_config() == again.to_config()
    assert isinstance(pipe.llm, CachedBackend)
    assert not leaks(json.dumps(pipe.llm._spec))  # the cache key's material and the entries'
    assert not leaks(repr(pipe) + repr(pipe.llm))
    assert assert_no_file_leaks(tmp_path) >= 1


def test_a_sweep_a_run_and_the_cli_leak_no_secret_anywhere(
    backend_class: type,
    loopback_llm: LoopbackLLM,
    tmp_path: Path,
    capfd: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.DEBUG)
    echo = f"Incorrect API key provided: {BODY} (also proj-{BODY}) for {secret_base(loopback_llm)}"

    def answer(received: object) -> Reply:
        text = json.dumps(getattr(received, "body", None))
        for category in ("bus", "hammer"):
            if category in text:
                if category == "hammer":  # the server refuses it, echoing the key unprefixed
                    return Reply(status=401, error_message=echo)
                return Reply(text=valid(category) + f"\n(the server echoes {BODY})")
        return Reply(text="?")

    loopback_llm.script(Reply(status=500, error_message=echo))  # a retry logs the echo
    loopback_llm.responder = answer
    manifest = make_manifest(tmp_path, categories=["bus", "hammer"])
    pipe = p2c.Pipeline(
        spec(backend_class, loopback_llm), strategy="resample", cache=tmp_path / "cache"
    )
    run = tmp_path / "run"
    result = sweep([pipe], manifest, out=run, executor="thread", max_error_rate=1.0)
    assert result is not None
    records = read_records(run)
    kinds = {r["type"] for r in records}
    assert {"sweep", "answer", "attempt", "trial"} <= kinds, kinds
    errors = [r["error"]["message"] for r in records if r["type"] == "attempt" and "error" in r]
    assert errors and all(REDACTED in message for message in errors), errors

    crafted = pipe.run("bus")
    assert crafted.ok
    crafted.save(tmp_path / "result")
    saved = json.loads((tmp_path / "result" / "attempts.json").read_text())
    assert saved["config"]["backend"]["api_base"].startswith("http://***@127.0.0.1:")
    assert f"the server echoes {REDACTED}" in saved["attempts"][0]["response"]["text"]
    assert p2c.CraftResult.load(tmp_path / "result").ok

    with pytest.raises(LLMAuthenticationError) as raised:
        p2c.Pipeline(spec(backend_class, loopback_llm)).run("hammer")
    assert REDACTED in str(raised.value) and not leaks(str(raised.value))

    code = main(["generate", "--debug", "--category", "hammer", "--llm", "openai/loopback-model",
                 "--backend", backend_class._type.removesuffix(".v1"),
                 "--api-base", secret_base(loopback_llm), "--api-key-env",
                 "P2C_REDACTION_TEST_KEY", "--out", str(tmp_path / "cli")])  # fmt: skip
    assert code == 3
    out, err = capfd.readouterr()
    assert "LLM error" in err
    shown = [out, err, caplog.text, *(r.getMessage() for r in caplog.records)]
    assert not [(text, leaks(text)) for text in shown if leaks(text)]
    assert assert_no_file_leaks(tmp_path) >= 5
    first = loopback_llm.requests[0]  # the secrets were really sent, only never shown
    assert QUERY_KEY in first.path
    sent = first.headers.get("authorization", "")  # httpx sends the userinfo as Basic auth
    assert sent == "Basic " + base64.b64encode(f"alice:{PASSWORD}".encode()).decode()


def test_error_messages_from_every_failure_are_redacted(
    backend_class: type, loopback_llm: LoopbackLLM
) -> None:
    echo = f"key {BODY} url {secret_base(loopback_llm)}"
    for status in (400, 401, 429, 500):
        loopback_llm.reset()
        loopback_llm.default = Reply(status=status, error_message=echo)
        backend = p2c.llm_backends.build({**spec(backend_class, loopback_llm, max_retries=0)})
        with pytest.raises(LLMError) as raised:
            p2c.Pipeline(backend).run("bus")
        assert not leaks(str(raised.value)), (status, str(raised.value))


def test_children_of_the_http_loggers_are_filtered_too(caplog: pytest.LogCaptureFixture) -> None:
    """A logger's filters see only its own records: ``openai._base_client`` logs each request's
    URL at DEBUG (userinfo and query key included) and must be filtered itself."""
    from prompt2craft.llm.litellm_backend import _load_litellm
    from prompt2craft.llm.redact import REDACTING_FILTER

    _load_litellm()
    child = logging.getLogger("openai._base_client")
    assert REDACTING_FILTER in child.filters
    with caplog.at_level(logging.DEBUG, logger="openai._base_client"):
        child.debug("HTTP Request: POST http://alice:Pw0rd-child-5ecret@127.0.0.1:1/v1?api_key=Q1")
    assert "Pw0rd-child-5ecret" not in caplog.text and "api_key=Q1" not in caplog.text
