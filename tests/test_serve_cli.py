"""``demcal serve``: its command line (bad folder, host warning, busy port, Ctrl-C)."""

from __future__ import annotations

import socket
import signal
import urllib.request

from cli_helpers import run
from serve_helpers import group_alive, make_campaign, start_server, stop_server


def test_missing_or_file_dir_is_a_one_line_error(tmp_path, capsys, monkeypatch):
    code, out, err = run(["serve", tmp_path / "nope"], capsys, monkeypatch)
    assert code == 2 and err.startswith("error: ") and err.count("\n") == 1 and "no such" in err
    (tmp_path / "f").write_text("x")
    code, _, err = run(["serve", tmp_path / "f"], capsys, monkeypatch)
    assert code == 2 and "not a directory" in err


def test_bad_port_and_busy_port_are_one_line_errors(tmp_path, capsys, monkeypatch):
    code, _, err = run(["serve", tmp_path, "--port", "70000"], capsys, monkeypatch)
    assert code == 2 and "--port must be 0-65535" in err
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        code, _, err = run(["serve", tmp_path, "--port", port], capsys, monkeypatch)
    assert code == 2 and err.startswith(f"error: cannot listen on 127.0.0.1:{port}")


def test_ctrl_c_stops_it_and_leaves_no_process(tmp_path):
    make_campaign(tmp_path / "c", n_done=1, n_failed=0)
    proc, url = start_server(tmp_path)
    assert url.startswith("http://127.0.0.1:")
    with urllib.request.urlopen(url + "/api/campaigns", timeout=5) as r:
        assert r.status == 200
    err = proc.stderr
    code = stop_server(proc)
    assert code == 0
    assert not group_alive(proc.pid)
    assert err.closed


def test_another_host_warns(tmp_path):
    # 127.0.0.2 is loopback (nothing is exposed by the test) but not one of the local names
    proc, url = start_server(tmp_path, "--host", "127.0.0.2")
    try:
        assert url.startswith("http://127.0.0.2:")
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=15)
    assert proc.returncode == 0
    assert "warning: --host 127.0.0.2" in err and "other machines" in err
    assert not group_alive(proc.pid)
