import json

import pytest

from gridcov.cli import main

from conftest import MAPS


def test_info_prints_summary(capsys):
    assert main(["info", str(MAPS / "slam" / "intel.yaml")]) == 0
    out = capsys.readouterr().out
    assert "848 rows x 888 cols" in out and "components  2570" in out


def test_info_json(capsys):
    assert main(["info", str(MAPS / "movingai" / "den001d.map"), "--resolution", "0.1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rows"] == 80 and summary["resolution_m"] == 0.1


@pytest.mark.parametrize("argv, message", [
    (["info", "missing.png"], "gridcov: error: missing.png: no such map file"),
    (["info", str(MAPS / "slam" / "intel.yaml"), "--resolution", "abc"],
     "gridcov info: error: Invalid value for '--resolution': 'abc' is not a valid float."),
    (["info", str(MAPS / "slam" / "intel.yaml"), "--resolution", "-2"],
     "gridcov: error: resolution: expected a finite number > 0, got -2.0"),
    (["info"], "gridcov info: error: Missing argument 'MAP'."),
])
def test_errors_exit_2_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == message
    assert "Traceback" not in captured.err
