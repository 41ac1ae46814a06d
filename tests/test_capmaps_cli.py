"""``ura capmap`` (issue 16): build / query / show / base-placement through the real CLI
entry point, and bad input as one message with exit status 2 and nothing stored touched."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from pg_helpers import one_numba_thread  # noqa: F401  (fixture)

from ura.diagrams.cli import main
from ura.systems.capmaps.db import open_store
from ura.systems.capmaps.evaluate import evaluate_voxels
from ura.systems.capmaps.poses import voxel_center_of
from ura.systems.capmaps.spec import MapSpec

pytestmark = pytest.mark.usefixtures("one_numba_thread")
BUILD = ["capmap", "build", "--robot", "ur5", "--resolution", "6", "--directions", "8",
         "--rolls", "2", "--no-progress"]
SPEC = MapSpec("ur5", 6, 8, 2)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> str:
    db = str(tmp_path_factory.mktemp("capcli") / "map.sqlite")
    assert main([*BUILD, "--db", db, "--json"]) == 0
    return db


def _json(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_help_lists_the_four_commands() -> None:
    out = subprocess.run([sys.executable, "-m", "ura.diagrams.cli", "capmap", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for cmd in ("build", "query", "show", "base-placement"):
        assert cmd in out.stdout


def test_build_then_query_prints_the_voxel_indices(built, capsys) -> None:
    ref = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    vid = int(np.argmax(ref.D))
    x, y, z = voxel_center_of(SPEC, np.array([vid]))[0]
    assert main(["capmap", "query", "--db", built, "--robot", "ur5", "--position", str(x),
                 str(y), str(z), "--json"]) == 0
    out = _json(capsys)
    assert out["voxel_id"] == vid and out["B_k"] is True and out["C_k"] is None
    assert out["D_k"] == pytest.approx(ref.D[vid], abs=1e-12)
    assert out["M_k"] == pytest.approx(ref.M[vid], rel=1e-12)
    # resuming a finished build writes nothing
    assert main([*BUILD, "--db", built, "--json"]) == 0
    again = _json(capsys)
    assert again["batches_written"] == 0 and again["batches_skipped"] == again["batches_total"]
    assert main(["capmap", "query", "--db", built, "--robot", "ur5", "--box", "-2", "-2", "-2",
                 "2", "2", "2", "--json"]) == 0
    box = _json(capsys)
    assert box["voxels"] == SPEC.n_voxels
    assert box["mean_D"] == pytest.approx(ref.D.mean(), rel=1e-12)


@pytest.mark.parametrize("argv, message", [
    (["--robot", "ur7"], "unknown robot 'ur7'"),
    (["--resolution", "0"], "resolution must be a positive integer"),
    (["--resolution", "7"], "built for another map"),
    (["--rolls", "3"], "built for another map"),
])
def test_bad_build_input_is_exit_2_and_touches_nothing(built, capsys, argv, message) -> None:
    before = open_store(built).dump()
    args = list(BUILD)
    for flag, value in zip(argv[::2], argv[1::2], strict=True):
        args[args.index(flag) + 1] = value
    assert main([*args, "--db", built]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ura: error: ") and message in err and err.count("\n") == 1
    assert open_store(built).dump() == before


@pytest.mark.parametrize("db, message", [
    ("{tmp}/absent.sqlite", "no capability-map database"),
    ("postgresql://u@/x?host={tmp}/nosock&port=5432", "cannot reach the database"),
])
def test_unreachable_database_is_exit_2(tmp_path, capsys, db, message) -> None:
    url = db.format(tmp=tmp_path)
    assert main(["capmap", "query", "--db", url, "--robot", "ur5", "--position", "0", "0",
                 "0"]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_query_of_a_robot_the_database_lacks_is_exit_2(built, capsys) -> None:
    assert main(["capmap", "query", "--db", built, "--robot", "panda", "--position", "0", "0",
                 "0"]) == 2
    assert "holds no map for robot 'panda'" in capsys.readouterr().err


def test_show_writes_the_heat_map_replay_and_png(built, tmp_path, capsys) -> None:
    out_dir = tmp_path / "views"
    assert main(["capmap", "show", "--db", built, "--robot", "ur5", "--index", "D",
                 "--cut-axis", "y", "--cut", "0", "--out", str(out_dir), "--json"]) == 0
    out = _json(capsys)
    ref = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    centers = voxel_center_of(SPEC, np.arange(SPEC.n_voxels))
    assert out["voxels_shown"] == int((ref.B & (centers[:, 1] <= 0)).sum()) > 0
    assert out["range"] == pytest.approx([ref.D[ref.B].min(), ref.D[ref.B].max()])
    html = (out_dir / "capmap_ur5_D.html").read_text()
    assert "<html" in html.lower() and len(html) > 10_000
    png = (out_dir / "capmap_ur5_D.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and out["panels"] == ["D", "M"]
    assert main(["capmap", "show", "--db", built, "--robot", "ur5", "--index", "C",
                 "--out", str(out_dir)]) == 2
    assert "no C_k values" in capsys.readouterr().err


@pytest.mark.slow
def test_show_draws_the_solutions_of_one_voxel(built, tmp_path, capsys) -> None:
    ref = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    vid = int(np.argmax(ref.D))
    x, y, z = voxel_center_of(SPEC, np.array([vid]))[0]
    assert main(["capmap", "show", "--db", built, "--robot", "ur5", "--voxel", str(x), str(y),
                 str(z), "--out", str(tmp_path), "--json"]) == 0
    out = _json(capsys)
    assert out["solutions_drawn"] == min(64, int((ref.sol_voxel == vid).sum()))
    assert "set_animation" in (tmp_path / "capmap_ur5_D.html").read_text()


def test_base_placement_prints_the_best_bases(built, capsys) -> None:
    ref = evaluate_voxels(SPEC, np.arange(SPEC.n_voxels))
    vid = int(np.argmax(ref.D))
    c = voxel_center_of(SPEC, np.array([vid]))[0]
    # two task poses at that voxel, seen from a base at (1, 0, 0); orientations: the
    # voxel's first reachable samples
    from ura.systems.capmaps.poses import pose_rotations

    p = np.flatnonzero(ref.reachable[vid])[:2]
    tasks = np.array([np.eye(4)] * 2)
    tasks[:, :3, :3] = pose_rotations(SPEC)[p]
    tasks[:, :3, 3] = c + [1.0, 0.0, 0.0]
    f = built + ".tasks.json"
    with open(f, "w") as fh:
        json.dump(tasks.tolist(), fh)
    step = SPEC.voxel_size
    assert main(["capmap", "base-placement", "--db", built, "--robot", "ur5", "--tasks", f,
                 "--grid", str(1 - step), "-0", "0", str(1 + step), "0", "0", str(step),
                 "--json"]) == 0
    out = _json(capsys)
    assert out["candidates"] == 3 and out["tasks"] == 2
    best = out["best"][0]
    assert all(best["reached"]) and best["position"][0] == pytest.approx(1.0)
    assert main(["capmap", "base-placement", "--db", built, "--robot", "ur5", "--grid", "0",
                 "0", "0", "0", "0", "0", "0.1"]) == 2
    assert "at least one --task" in capsys.readouterr().err


def test_the_panda_builds_queries_and_places(tmp_path, capsys) -> None:
    db = str(tmp_path / "panda.sqlite")
    spec = MapSpec("panda", 5, 8, 1, q7_samples=2)
    assert main(["capmap", "build", "--robot", "panda", "--resolution", "5", "--directions",
                 "8", "--rolls", "1", "--q7-samples", "2", "--no-progress", "--db", db]) == 0
    capsys.readouterr()
    ref = evaluate_voxels(spec, np.arange(spec.n_voxels))
    vid = int(np.argmax(ref.D))
    x, y, z = voxel_center_of(spec, np.array([vid]))[0]
    assert main(["capmap", "query", "--db", db, "--robot", "panda", "--position", str(x),
                 str(y), str(z), "--json"]) == 0
    out = _json(capsys)
    assert out["voxel_id"] == vid and ref.D[vid] > 0
    assert out["D_k"] == pytest.approx(ref.D[vid], abs=1e-12)
    # a task pose = a reachable sample of that voxel, seen from a base at x = 0.5 m (a grid
    # point): the best base reaches it
    from ura.systems.capmaps.poses import pose_rotations

    task = np.eye(4)
    task[:3, :3] = pose_rotations(spec)[np.flatnonzero(ref.reachable[vid])[0]]
    task[:3, 3] = [x + 0.5, y, z]
    (tmp_path / "task.json").write_text(json.dumps([task.tolist()]))
    assert main(["capmap", "base-placement", "--db", db, "--robot", "panda", "--tasks",
                 str(tmp_path / "task.json"), "--grid", "0", "0", "0", "1", "0", "0", "0.25",
                 "--json"]) == 0
    best = _json(capsys)["best"][0]
    assert all(best["reached"]) and best["mean_manipulability"] > 0
    # the UR5's database refuses a Panda build of another discretisation
    assert main(["capmap", "build", "--robot", "ur5", "--resolution", "5", "--directions",
                 "8", "--rolls", "1", "--no-progress", "--db", db]) == 2
    assert "built for another map" in capsys.readouterr().err


def test_an_unknown_collision_scene_is_exit_2_before_the_database_exists(tmp_path,
                                                                          capsys) -> None:
    db = tmp_path / "new.sqlite"
    assert main([*BUILD, "--db", str(db), "--collision", "no_such_scene"]) == 2
    err = capsys.readouterr().err
    assert "unknown collision scene 'no_such_scene'" in err and "self, wall" in err
    assert not db.exists()
