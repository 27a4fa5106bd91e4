"""``colontwin sweep``: scenes run concurrently (one per worker), a failing one reported while the others finish,
and ``sweep.md`` tabulating status, wall time and the peak pressures of both readings.

Three scenes on the quick mesh, two workers, the direct driver: ``entrainment`` (EP alone, 4 EP steps), ``healthy``
(one coupled step after the cached 16 s warm-up, P1/P1 mechanics) and a scene file whose patch lies outside the tube
(valid for the schema, refused when the mesh is built: the run fails at once).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import colontwin
from colontwin import cli

SRC = Path(colontwin.__file__).resolve().parents[1]


def test_sweep_runs_scenes_concurrently_and_reports_each(tmp_path):
    bad = tmp_path / "bad_patch.toml"
    bad.write_text('description = "patch beyond the tube end"\n[geometry]\ncenter_z = 60.0\n')
    out = tmp_path / "sweep"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-m", "colontwin.cli", "sweep", "entrainment", "healthy_3d", str(bad),
                        "--workers", "2", "--quick", "--driver", "direct", "--t-end", "0.4", "--warmup", "16",
                        "--set", "mechanics.element=P1P1", "--out", str(out)],
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 1, r.stderr[-3000:]  # one scene failed
    assert r.stdout.splitlines()[-1] == f"sweep: 2 of 3 completed; table in {out / 'sweep.md'}"
    assert "bad_patch: failed (exit 1): run failed: ValueError: parameter 'center_z'" in r.stderr
    rows = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in (out / "sweep.md").read_text().splitlines()
            if line.startswith("| ") and not line.startswith("| scene") and not line.startswith("| ---")}
    assert list(rows) == ["entrainment", "healthy_3d", "bad_patch"]
    assert rows["entrainment"][1] == "completed" and "(EP alone)" in rows["entrainment"][5]
    assert rows["healthy_3d"][1] == "completed" and rows["healthy_3d"][3] == "1"
    catheter, lame = (list(map(float, rows["healthy_3d"][k].strip(" |").split(" / "))) for k in (5, 6))
    assert catheter[0] <= catheter[1] <= catheter[2] and catheter[2] > 0.1 and lame[0] <= lame[1] <= lame[2]
    assert rows["bad_patch"][1].startswith("failed: run failed: ValueError: parameter 'center_z'")
    for name in rows:
        assert (out / name / "run.log").is_file(), name
    assert (out / "healthy_3d" / "hrm.csv").is_file() and (out / "entrainment" / "u_i.csv").is_file()


def test_sweep_checks_every_scene_before_running(capsys, tmp_path):
    assert cli.main(["sweep", "healthy_3d", "healthy_3d", "--out", str(tmp_path / "a")]) == 2
    assert "would both write healthy_3d/" in capsys.readouterr().err
    assert cli.main(["sweep", "healthy_3d", "no_such_scene", "--out", str(tmp_path / "b")]) == 2
    assert "no scene 'no_such_scene'" in capsys.readouterr().err
    assert cli.main(["sweep", "healthy_3d", "--set", "ep.D_sss=1", "--out", str(tmp_path / "c")]) == 2
    assert cli.main(["sweep", "healthy_3d", "--workers", "0", "--out", str(tmp_path / "d")]) == 2
    assert not any((tmp_path / x).exists() for x in "abcd")
