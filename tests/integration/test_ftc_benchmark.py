"""quadsim benchmark-ftc: the quick run writes its table, figures and record; bad input exits 2."""

import pytest

from quadsim.cli import ExitCode, main


def test_quick_benchmark_records_the_table(tmp_path, capsys):
    doc = tmp_path / "bench.md"
    doc.write_text("# Title\n\nkept text\n", encoding="utf-8")
    argv = ["benchmark-ftc", "--quick", "--controllers", "cascade,ftc", "--dpi", "30"]
    code = main([*argv, "--out", str(tmp_path / "out"), "--record", str(doc)])
    out = capsys.readouterr().out
    assert code == ExitCode.OK
    assert "| rotor_loss_0ms | ftc | altitude loss |" in out
    text = doc.read_text(encoding="utf-8")
    assert text.startswith("# Title\n\nkept text\n")
    assert "Made by `quadsim benchmark-ftc --quick --controllers cascade,ftc`" in text
    figures = sorted(p.name for p in (tmp_path / "out").glob("*.png"))
    assert figures == ["hover.png", "lee_helix.png", "loss50_hover.png", "rotor_loss_0ms.png"]
    # A second run replaces the recorded table instead of appending another.
    assert (
        main([*argv, "--no-figures", "-q", "--out", str(tmp_path / "o2"), "--record", str(doc)])
        == 0
    )
    assert doc.read_text(encoding="utf-8").count("Made by") == 1


def test_unknown_controller_exits_2(tmp_path, capsys):
    code = main(["benchmark-ftc", "--quick", "--controllers", "pid", "--out", str(tmp_path)])
    assert code == ExitCode.USAGE
    assert "unknown controller 'pid'" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["hover", "rotor_loss_130ms"])
def test_recorded_doc_has_the_command_and_rows(name):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "ftc-benchmark.md").read_text("utf-8")
    assert "Made by `quadsim benchmark-ftc`" in text
    assert f"| {name} |" in text


def test_closed_loop_demo_recovers(tmp_path, capsys):
    code = main(["demo", "--duration", "4", "--out", str(tmp_path), "--dpi", "30"])
    out = capsys.readouterr().out
    assert code == ExitCode.OK
    assert (tmp_path / "closed_loop.png").exists()
    loss = float(out.split("altitude loss ")[1].split(" m")[0])
    assert loss < 3.0
