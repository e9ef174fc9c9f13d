import subprocess
import sys


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "demcal", *args], capture_output=True, text=True)


def test_help_lists_and_exits_zero():
    res = run_cli("--help")
    assert res.returncode == 0
    assert "Usage" in res.stdout


def test_version():
    res = run_cli("--version")
    assert res.returncode == 0
    assert res.stdout.strip()


def test_unknown_verb_is_usage_error():
    res = run_cli("no-such-verb")
    assert res.returncode == 2
