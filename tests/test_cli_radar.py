"""`radarbrake radar --out DIR`: prints detections against truth and writes the PNGs."""

import importlib
import sys

from train import cli


def test_radar_demo_prints_the_table_and_writes_pngs(tmp_path, capsys):
    assert cli.main(["radar", "--out", str(tmp_path), "--seed", "1"]) == 0
    text = capsys.readouterr().out
    assert "pairing = 'angle'" in text and "pairing = 'frequency_order'" in text
    assert "matched" in text and "missed" in text
    # Angle pairing finds all four targets of the demo scene.
    angle_part = text.split("pairing = 'frequency_order'")[0]
    assert "4 matched, 0 missed, 0 ghost(s)" in angle_part
    for name in ("beam_beat_maps.png", "birdseye_angle.png", "birdseye_frequency_order.png"):
        png = tmp_path / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_subcommands_are_imported_lazily():
    sys.modules.pop("train.radar_demo", None)
    parser = cli.build_parser()
    assert "train.radar_demo" not in sys.modules
    assert "radar" in parser.format_help()
    importlib.import_module("train.radar_demo")


def test_unknown_or_missing_subcommand_is_a_usage_error(capsys):
    for argv in ([], ["fly"], ["radar"]):
        try:
            cli.main(argv)
        except SystemExit as exc:
            assert exc.code == 2
        else:
            raise AssertionError(f"{argv} should be a usage error")
