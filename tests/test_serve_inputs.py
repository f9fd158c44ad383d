"""What ``gearwatch serve`` is given, refused in one line before it runs (issue 34, item 7): a
speed of inf (it shed every sample and exited 0), options a source does not take, a bitrate that
is not a number (passed on silently), an empty token file (writes silently off), a port in use
(a 32-line traceback). Loopback only."""

from __future__ import annotations

import socket

import pytest

from monitor.cli import main
from monitor.service.sources import SourceError, parse_source


@pytest.mark.parametrize(
    ("uri", "says"),
    [
        ("replay://run.mcap?speed=inf", "speed='inf' must be a finite number >= 0"),
        ("replay://run.mcap?speed=nan", "speed='nan' must be a finite number >= 0"),
        ("replay://run.mcap?sped=2", "unknown option(s) sped for replay:// (it takes speed, loop)"),
        ("follow://run.mcap?idle_s=0", "idle_s='0' must be a number of seconds > 0"),
        ("follow://run.mcap?idle=5", "unknown option(s) idle for follow:// (it takes idle_s)"),
        ("can://socketcan/can0?dbc=rig.dbc&bitrate=abc", "bitrate='abc' must be a whole number"),
    ],
)
def test_a_source_option_that_cannot_work_is_refused(uri, says):
    with pytest.raises(SourceError) as exc:
        parse_source(uri)
    assert says in str(exc.value)


def test_the_options_a_source_takes_pass():
    assert parse_source("replay://run.mcap?speed=4").options == {"speed": "4"}
    assert parse_source("follow://run.mcap?idle_s=2.5").options == {"idle_s": "2.5"}
    assert parse_source("can://socketcan/can0?dbc=rig.dbc&bitrate=500000&fd=true").options["bitrate"] == "500000"


def test_an_empty_token_file_is_a_usage_error(tmp_path, short_rig_log, capsys):
    token = tmp_path / "token"
    token.write_text("\n")
    args = ["serve", "--gearbox", "scuffing-rig", "--source", f"replay://{short_rig_log}?speed=0", "--http", "off",
            "--db", str(tmp_path / "s.db"), "--exit-when-done", "--token-file", str(token)]  # fmt: skip
    assert main(args) == 2
    assert f"error: --token-file {token}: its first line is empty (it holds the API token)" in capsys.readouterr().err


def test_a_port_in_use_is_one_line_and_exit_1(tmp_path, short_rig_log, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as held:
        held.bind(("127.0.0.1", 0))
        held.listen(1)
        port = held.getsockname()[1]
        args = ["serve", "--gearbox", "scuffing-rig", "--source", f"replay://{short_rig_log}?speed=0",
                "--http", f"127.0.0.1:{port}", "--db", str(tmp_path / "s.db"), "--exit-when-done"]  # fmt: skip
        assert main(args) == 1
    err = capsys.readouterr().err
    assert f"error: --http 127.0.0.1:{port}: cannot listen there" in err and "Traceback" not in err


def test_a_body_in_an_unknown_charset_or_nested_too_deep_is_a_400(rig_config, short_rig_log, tmp_path):
    # both answered 500; the body is 10 kB, under the API's 64 kB limit, nested 5000 deep
    import asyncio

    from aiohttp.test_utils import TestClient, TestServer

    from monitor.service.http import build_app
    from monitor.service.runtime import GearboxSpec, Service

    service = Service([GearboxSpec(("scuffing-rig",), rig_config)], [parse_source(f"replay://{short_rig_log}?speed=0")],
                      db_path=str(tmp_path / "s.db"), http=None, token="t0ken")  # fmt: skip
    w = service.workers["scuffing-rig"]
    w.start()
    assert w.ready.wait(120)
    url = "/api/gearboxes/scuffing-rig/alarms/rms_high/shelve"

    async def post(data: bytes, content_type: str) -> tuple[int, str]:
        app, _ = build_app(service)
        async with TestClient(TestServer(app, host="127.0.0.1")) as client:
            r = await client.post(url, data=data, headers={"Authorization": "Bearer t0ken", "Content-Type": content_type})
            doc = await r.json()
            return r.status, doc.get("error", "") if isinstance(doc, dict) else ""

    try:
        assert asyncio.run(post(b'{"duration_s": 60}', "application/json; charset=klingon"))[0] in (200, 409)
        assert asyncio.run(post(b'{"duration_s": 60', "application/json; charset=klingon")) == (
            400, "the request body is not JSON (UTF-8)")  # fmt: skip
        assert asyncio.run(post(b"[" * 5000 + b"]" * 5000, "application/json")) == (400, "the request body nests too deep")
    finally:
        w.stop()
        w.wait(30)
