"""Videos of runs: the same run gives the same frames and bytes; the ego and the traffic are where the trace says."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from cosim.cli import main
from cosim.render import SCALING_PX_PER_M, SIZE_PX, Renderer, mu_colour
from cosim.video import frames_of_run
from tests.conftest import ROOT

NOMINAL = str(ROOT / "scenarios" / "paper" / "nominal.yaml")
WET = str(ROOT / "scenarios" / "wet_curve.yaml")
EGO = (50, 200, 0)  # highway-env's VehicleGraphics.EGO_COLOR
TRAFFIC = (100, 200, 255)  # VehicleGraphics.BLUE


def mask(frame: np.ndarray, colour) -> np.ndarray:
    return np.all(Renderer.rgb(frame) == np.array(colour, dtype=np.uint8), axis=2)


def digests(run_dir) -> list[str]:
    return [hashlib.sha256(f.tobytes()).hexdigest() for f in frames_of_run(run_dir)]


def test_straight_road_frame_shows_the_ego_at_its_lateral_offset(tmp_path):
    out = tmp_path / "run"
    assert main(["run", NOMINAL, "--out", str(out), "--set", "initial_state.e_y=1.5", "--set", "steps=20",
                 "--video"]) == 0
    frame = next(frames_of_run(out)).copy()
    assert frame.shape == (SIZE_PX[1], SIZE_PX[0], 4)
    rows, cols = np.nonzero(mask(frame, EGO))
    assert abs(cols.mean() - 0.3 * SIZE_PX[0]) < 4.0  # the camera follows the ego (headlights: not green)
    road_rows = np.nonzero(mask(frame[:, 560:600], mu_colour(1.0)).any(axis=1))[0]  # asphalt ahead of the ego
    lane_centre = 0.5 * (road_rows.min() + road_rows.max())
    # e_y = +1.5 m is to the left of the lane: up on the screen, by e_y * scaling pixels
    assert lane_centre - rows.mean() == pytest.approx(1.5 * SCALING_PX_PER_M, abs=1.5)
    assert (out / "video.mp4").stat().st_size > 1000


@pytest.mark.slow
def test_same_run_same_frames_and_bytes_traffic_where_sumo_put_it(tmp_path):
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert main(["run", WET, "--out", str(out), "--set", "duration_s=4.0", "--video", "--gif"]) == 0
        runs.append(out)
    assert digests(runs[0]) == digests(runs[1])
    assert (runs[0] / "video.mp4").read_bytes() == (runs[1] / "video.mp4").read_bytes()
    assert (runs[0] / "video.gif").stat().st_size > 1000

    import imageio_ffmpeg

    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(runs[0] / "video.mp4"))
    assert n_frames == 80  # one per step of 0.05 s over 4 s

    # the nearest vehicle ahead is drawn at its SUMO position relative to the ego
    with np.load(runs[0] / "render_0.npz") as d:
        first = d["traffic_xyh"][0]
    import csv

    row = next(csv.DictReader((runs[0] / "trace.csv").open()))
    dx_m = float(first[0]) - float(row["x"])
    frame = next(frames_of_run(runs[0])).copy()
    _, cols = np.nonzero(mask(frame, TRAFFIC))
    ego_cols = np.nonzero(mask(frame, EGO))[1]
    assert 0 < dx_m * SCALING_PX_PER_M < 0.7 * SIZE_PX[0]  # in view
    assert cols.min() - ego_cols.min() == pytest.approx(dx_m * SCALING_PX_PER_M, abs=3.0)


@pytest.mark.slow
def test_vehicles_behind_the_ego_are_drawn_behind_it(tmp_path):
    """The bridge reports traffic up to BEHIND_M behind the ego for the video; V2X still sees only ahead."""
    import csv

    out = tmp_path / "run"
    assert main(["run", WET, "--out", str(out)]) == 0  # a vehicle comes within ~40 m behind by t = 28 s
    rows = list(csv.DictReader((out / "trace.csv").open()))
    with np.load(out / "render_0.npz") as d:
        counts = d["traffic_counts"]
    more = [k for k in range(1, len(counts)) if counts[k] > float(rows[k]["vehicles_ahead"])]
    assert more, "no vehicle behind the ego in the render log"
    k = more[-1]
    for i, frame in enumerate(frames_of_run(out)):
        if i == k:
            frame = frame.copy()
            break
    hx, hy = (float(rows[k][c]) - float(rows[k - 1][c]) for c in ("x", "y"))  # the ego's direction of travel
    er, ec = np.nonzero(mask(frame, EGO))
    tr, tc = np.nonzero(mask(frame, TRAFFIC))
    along_px = (tc - ec.mean()) * hx - (tr - er.mean()) * hy  # screen rows grow downwards
    assert (along_px < -10.0 * SCALING_PX_PER_M * np.hypot(hx, hy)).any()  # a vehicle drawn > 10 m behind


def test_render_cli_exits_2_on_a_bad_run_dir(tmp_path, capsys):
    assert main(["render", str(tmp_path / "missing")]) == 2
    assert "not a run folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["render", str(tmp_path / "empty")]) == 2
    assert "no trace.csv" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "trace.csv").write_text("a,b\n1,2\n")
    assert main(["render", str(bad)]) == 2
    assert "expected a cosim trace" in capsys.readouterr().err


def test_world_env_rgb_array_goes_through_the_renderer():
    from cosim.world_env import WorldEnv

    env = WorldEnv({"scenario": {"road": {"kind": "straight"}}, "max_episode_steps": 10}, render_mode="rgb_array")
    try:
        env.reset(seed=0, options={"x0": [0.0, 0.0, 0.0, 0.0]})
        env.step(np.zeros(1, dtype=np.float32))
        img = env.render()
    finally:
        env.close()
    assert img.shape == (SIZE_PX[1], SIZE_PX[0], 3) and img.dtype == np.uint8
    ego = np.all(img == np.array(EGO, dtype=np.uint8), axis=2)
    assert ego.sum() > 50 and abs(np.nonzero(ego)[1].mean() - 0.3 * SIZE_PX[0]) < 4.0


@pytest.mark.slow
def test_a_split_run_renders_the_same_video_as_the_embedded_one(tmp_path):
    """The world process records what the video needs and sends it on the road frames: same side file, same MP4."""
    wet = str(ROOT / "scenarios/wet_curve.yaml")
    for mode in ("embedded", "split"):
        argv = ["run", wet, "--out", str(tmp_path / mode), "--set", "duration_s=4", "--video"]
        assert main(argv + (["--split"] if mode == "split" else [])) == 0
    for name in ("render_0.npz", "video.mp4"):
        assert (tmp_path / "split" / name).read_bytes() == (tmp_path / "embedded" / name).read_bytes(), name
