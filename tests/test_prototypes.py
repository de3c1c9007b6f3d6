"""Loading prototype files: a malformed file or one that is not force closure is a clear
error naming the file; a good file loads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import DATA_DIR, load_prototype


def _write(folder: Path, name: str, data: object) -> Path:
    path = folder / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def _good() -> dict[str, object]:
    """The built-in `barrel7` (7 frictionless contacts, Q_proto 0.086) as a dict."""
    return json.loads((DATA_DIR / "barrel7.json").read_text())


def test_a_good_file_loads(tmp_path: Path) -> None:
    proto = load_prototype(_write(tmp_path, "copy7.json", _good()))
    assert proto.n_contacts == 7 and proto.friction is None
    assert proto.quality == pytest.approx(load_prototype("barrel7").quality)


@pytest.mark.parametrize(
    "data",
    [
        "{not json",
        [1, 2, 3],
        {k: v for k, v in _good().items() if k != "points"},
        _good() | {"points": [[0.0, 0.0]] * 7},
        _good() | {"points": "here"},
        _good() | {"torque_scale": "large"},
        _good() | {"normals": [[0.0, 0.0, 0.0]] * 7},
        _good() | {"friction": {"mu": 0.5}},
        _good() | {"friction": {"mu": -1.0, "edges": 6}},
    ],
    ids=[
        "not-json", "not-an-object", "no-points", "2d-points", "points-not-numbers",
        "bad-torque-scale", "zero-normals", "friction-without-edges", "negative-mu",
    ],
)  # fmt: skip
def test_a_malformed_file_is_an_error_naming_it(tmp_path: Path, data: object) -> None:
    path = _write(tmp_path, "broken_proto.json", data)
    with pytest.raises(InvalidInputError, match="broken_proto.json"):
        load_prototype(path)


def test_a_file_that_is_not_force_closure_is_an_error_naming_it(tmp_path: Path) -> None:
    # Two antipodal frictionless contacts: Q = 0 (nothing resists a sideways push).
    two = {"name": "two", "object": "prototype_barrel.stl", "torque_scale": 1.0}
    two |= {"points": [[1, 0, 0], [-1, 0, 0]], "normals": [[1, 0, 0], [-1, 0, 0]]}
    path = _write(tmp_path, "two_contacts.json", two | {"quality": 0.3})
    with pytest.raises(InvalidInputError, match=r"two_contacts\.json.*not force closure"):
        load_prototype(path)
    # Three fingertips with friction on one side of a box: no closure either.
    side = _good() | {"friction": {"mu": 0.5, "edges": 6}}
    side |= {"points": [[0.03, 0, 0], [0.03, 0.01, 0], [0.03, 0, 0.01]]}
    side |= {"normals": [[1, 0, 0]] * 3}
    with pytest.raises(InvalidInputError, match="one_side.json.*not force closure"):
        load_prototype(_write(tmp_path, "one_side.json", side))


def test_an_unknown_name_lists_the_valid_ones() -> None:
    with pytest.raises(InvalidInputError, match="power7"):
        load_prototype("no_such_prototype")
