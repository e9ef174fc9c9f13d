import pytest

from demcal.config.base import StrictModel, load_toml
from demcal.errors import InputError


class Table(StrictModel):
    a: float
    b: int = 1


def test_valid(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("a = 2.5\n")
    assert load_toml(p, Table).a == 2.5


@pytest.mark.parametrize(
    "text, fragment",
    [("a = 1\nc = 2\n", "c: unknown key"), ("b = 2\n", "a: missing key"), ("a = [\n", "not valid TOML")],
)
def test_one_line_errors(tmp_path, text, fragment):
    p = tmp_path / "c.toml"
    p.write_text(text)
    with pytest.raises(InputError) as info:
        load_toml(p, Table)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_toml(tmp_path / "nope.toml", Table)
