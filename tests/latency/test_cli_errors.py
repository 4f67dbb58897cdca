"""`hover-gs latency` refuses bad input with one line and a non-zero exit, before opening anything."""
import pytest

from groundstation.cli import main


@pytest.mark.parametrize("argv, code, text", [
    (["--count", "0"], 2, "--count: must be at least 1"),
    (["--probe-rate", "-1"], 2, "--probe-rate: must be a positive finite rate"),
    (["--sysid", "300"], 2, "--sysid: must be 1..254"),
    (["--rate-sweep", "--decimations", "1,x"], 2, "--decimations: expected whole numbers"),
    (["--rate-sweep", "--decimations", "0,2"], 2, "--decimations: each decimation must be >= 1"),
    (["--link-profile", "wifi-magic"], 2, "unknown link profile 'wifi-magic'"),
    (["--link", "carrier-pigeon:coop"], 2, "carrier-pigeon:coop"),    # a malformed URL
])
def test_bad_input_is_one_line(argv, code, text, capsys):
    assert main(["latency", *argv]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hover-gs: error: ") and text in err[0], err
