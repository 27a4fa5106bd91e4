"""``colontwin compare`` on synthetic run folders: the Markdown table and the figure, the patch's gap against the
healthy run, runs with different times, and one-line errors (exit status 2) on bad input."""

import json

import numpy as np
import pytest

from colontwin import cli
from colontwin.manometry.hrm import write_hrm_csv

Z = (np.arange(36) + 0.5) * 50 / 36


def band(t, gain=None, v=2.5, t0=3.0):
    g = np.ones(36) if gain is None else gain
    return 0.05 + 1.2 * g[None, :] * np.exp(-((t[:, None] - t0 - Z[None, :] / v) ** 2) / 2.0)


def run_folder(path, scene, t, p, n=36):
    path.mkdir(parents=True)
    write_hrm_csv(path / "hrm.csv", t, p)
    write_hrm_csv(path / "hrm_lame.csv", t, -p)
    (path / "summary.json").write_text(json.dumps({"scene": scene, "preset": "quick", "reading": "catheter (lumen)",
                                                   "sensor_z_cm": list((np.arange(n) + 0.5) * 50 / n)}))
    return path


@pytest.fixture
def runs(tmp_path):
    t = np.arange(0.0, 30.0, 0.4)
    gain = np.ones(36)
    gain[16:20] = 0.4  # soft_patch: r_max = 3 cm at z = 25 cm covers sensors 17-20
    healthy = run_folder(tmp_path / "healthy_3d", "healthy_3d", t, band(t))
    soft = run_folder(tmp_path / "soft", "soft_patch", t, band(t, gain))
    t2 = np.arange(0.2, 26.0, 0.2)  # another H and t_end: compared on the common range, interpolated
    fine = run_folder(tmp_path / "fine", "healthy_3d", t2, band(t2))
    return tmp_path, healthy, soft, fine


def _err(capsys):
    return [line for line in capsys.readouterr().err.splitlines() if line]


def test_compare_writes_table_and_figure(runs, capsys):
    tmp, healthy, soft, fine = runs
    out = tmp / "cmp"
    assert cli.main(["compare", str(healthy), str(soft), str(fine), "--out", str(out)]) == 0
    assert "compared 3 run(s) on t in [0.4, 25.8] s" in capsys.readouterr().out
    md = (out / "compare.md").read_text()
    assert "| run | scene | rows | events | propagating | simultaneous |" in md
    assert "interpolated linearly" in md and "t in [0.4, 25.8] s" in md
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in md.splitlines() if line.startswith("| ") and line.count("|") == 15}
    assert rows["healthy_3d"][:6] == ["healthy_3d", "64", "1", "1", "0", "0"]
    assert rows["healthy_3d"][-3:] == ["-", "-", "-"]  # the reference, and no patch
    assert float(rows["healthy_3d"][7]) == pytest.approx(1.2, rel=0.01)  # amplitude (kPa)
    assert float(rows["healthy_3d"][8]) == pytest.approx(2 * np.sqrt(2 * np.log(2)), abs=0.4)  # duration (s)
    assert float(rows["healthy_3d"][9]) == pytest.approx(2.5, rel=0.02)  # velocity (cm/s)
    soft_row = rows["soft"]
    assert soft_row[2] == "1"  # 40 % of the band stays above the 25 % isobar: the band is not split
    assert float(soft_row[10]) == pytest.approx(0.4, rel=1e-3)  # patch peak ratio
    assert float(soft_row[11]) == pytest.approx(4 * 50 / 36, rel=0.01)  # gap width (cm)
    assert float(soft_row[12]) == pytest.approx(0.72, rel=0.01)  # gap depth (kPa)
    assert rows["fine"][-3:] == ["-", "-", "-"]  # healthy: no patch
    res = json.loads((out / "compare.json").read_text())
    assert res["interpolated"] and res["reference"] == "healthy_3d" and res["polarity"] == 1
    assert res["runs"][1]["patch_effect"]["patch_sensors"] == [17, 18, 19, 20]
    import matplotlib.image as mpimg

    img = mpimg.imread(out / "compare.png")
    assert img.shape[0] > 900 and img.shape[1] > 1000 and img[..., :3].std() > 0.05


def test_compare_lame_reading_and_scene_names(runs, capsys, monkeypatch):
    tmp, healthy, soft, _ = runs
    monkeypatch.chdir(tmp)
    (tmp / "out").mkdir()
    healthy.rename(tmp / "out" / "healthy_3d")
    assert cli.main(["-q", "compare", "healthy_3d", str(soft), "--reading", "lame", "--out", "lame"]) == 0
    res = json.loads((tmp / "lame" / "compare.json").read_text())
    assert res["polarity"] == -1 and res["runs"][0]["file"] == "hrm_lame.csv"
    assert res["runs"][1]["patch_effect"]["peak_ratio"] == pytest.approx(0.4, rel=1e-3)
    assert (tmp / "lame" / "compare.md").is_file() and (tmp / "lame" / "compare.png").is_file()


def test_compare_errors_are_one_line(runs, capsys, tmp_path):
    tmp, healthy, soft, _ = runs
    empty = tmp / "empty"
    empty.mkdir()
    cases = [
        ([str(healthy), str(empty)], f"{empty}: no hrm.csv"),
        ([str(tmp / "nowhere")], "not a run folder and not a scene of the catalogue"),
        (["stiff_patch"], "no run folder out/stiff_patch/"),
    ]
    t = np.arange(0.0, 30.0, 0.4)
    few = run_folder(tmp / "few", "healthy_3d", t, band(t)[:, :20], n=20)
    cases.append(([str(healthy), str(few)], "different sensor counts: healthy_3d 36, few 20"))
    late = run_folder(tmp / "late", "healthy_3d", t + 100, band(t))
    cases.append(([str(healthy), str(late)], "share no time range"))
    for argv, words in cases:
        assert cli.main(["compare", *argv, "--out", str(tmp / "x")]) == 2
        lines = _err(capsys)
        assert len(lines) == 1 and lines[0].startswith("colontwin: error: ") and words in lines[0], (argv, lines)
    assert not (tmp / "x").exists()


def test_compare_warns_when_the_reference_is_another_model(runs, capsys, tmp_path):
    """A patch run against the section's healthy run (the catalogue's `healthy`): one warning naming what differs."""
    tmp, healthy, soft, _ = runs
    for run, config in ((healthy, {"model": "axisymmetric", "section_cells": 4, "ep_preset": "fine"}),
                        (soft, {"model": "full", "section_cells": None, "ep_preset": "quick"})):
        s = json.loads((run / "summary.json").read_text())
        s["configuration"] = {"preset": "quick", "ep_dt": 0.1, **config}
        (run / "summary.json").write_text(json.dumps(s))
    assert cli.main(["compare", str(healthy), str(soft), "--out", str(tmp_path / "cmp")]) == 0
    warned = [e for e in _err(capsys) if "mixes in the discretisation" in e]
    assert len(warned) == 1 and "model (full vs axisymmetric)" in warned[0] and "ep_preset (quick vs fine)" in warned[0]
