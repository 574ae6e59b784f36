"""Episode rendering and video output (wildsim.view.render, eval.video): small, fast, skipped without GL.

Headless GL (MUJOCO_GL=egl) is set up by conftest.py before mujoco is imported.
"""

from __future__ import annotations

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.core import geometry
from wildsim.policies import baselines
from wildsim.sim.simulator import ObsLayout
from wildsim.view.render import EpisodeRenderer, read_video, record_episode, write_video

W, H, STEPS = 160, 120, 20


@pytest.fixture(scope="module")
def episode():
    cfg = resolve("paper-single", behaviour="crw")
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    sim, snaps = record_episode(cfg, lambda obs: baselines.act(obs, layout), seed=42, max_steps=STEPS)
    return cfg, sim, snaps


@pytest.fixture(scope="module")
def renderer(episode):
    _, sim, _ = episode
    try:
        r = EpisodeRenderer(sim.model, sim.ids, W, H)
    except RuntimeError as e:
        pytest.skip(f"offscreen GL unavailable: {e}")
    yield r
    r.close()


@pytest.fixture(scope="module")
def frames(episode, renderer):
    return [renderer.render(s) for s in episode[2]]


def test_record_episode(episode):
    _, sim, snaps = episode
    assert len(snaps) == STEPS
    assert [s["step"] for s in snaps] == list(range(1, STEPS + 1))
    s = snaps[-1]
    assert s["drone_pos"].shape == (1, 3) and s["animal_pos"].shape == (1, 3) and s["drone_quat"].shape == (1, 4)
    assert s["visible"].shape == (1, 1) and np.isfinite(s["disturbance"]).all() and np.isfinite(s["reward"])
    assert s["time"] == pytest.approx(STEPS * sim.cfg.world.dt)
    # Snapshots are copies: stepping on does not change them.
    before = s["drone_pos"].copy()
    sim.step(np.zeros((1, 1, 5)))
    np.testing.assert_array_equal(s["drone_pos"], before)


def test_record_every(episode):
    cfg = episode[0]
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    _, snaps = record_episode(cfg, lambda obs: baselines.act(obs, layout), seed=42, max_steps=STEPS, every=3)
    assert [s["step"] for s in snaps] == [3, 6, 9, 12, 15, 18]


def test_frames_shape_and_content(frames):
    assert len(frames) == STEPS
    for f in frames:
        assert f.shape == (H, 2 * W, 3) and f.dtype == np.uint8
        assert f.reshape(-1, 3).std(axis=0).max() > 5.0  # not one colour
        assert f[:, :W].std() > 1.0 and f[:, W:].std() > 1.0  # both panels drawn


def test_camera_frame_matches_yaw(episode, renderer):
    _, sim, snaps = episode
    s = snaps[-1]
    renderer.set_state(s)
    mj = geometry.paper_axes_from_mujoco(renderer.data.cam_xmat[sim.ids.camera[0]])
    np.testing.assert_allclose(mj, geometry.camera_axes(s["drone_yaw"][0], sim.ids.camera_pitch), atol=1e-9)


def _marker_pixel(cfg, sim, snap):
    """Pixel (row, col) of the target's marker disc in the drone-camera panel."""
    axes = geometry.camera_axes(snap["drone_yaw"][0], sim.ids.camera_pitch)
    c = axes @ (snap["animal_pos"][0] + [0.0, 0.0, 0.05] - snap["drone_pos"][0])
    f = (H / 2) / np.tan(np.radians(cfg.drones[0].vfov_deg) / 2)
    return int(round(H / 2 - f * c[2] / c[0])), int(round(W / 2 - f * c[1] / c[0]))


def test_drone_camera_shows_marker(episode):
    cfg, sim, snaps = episode
    snap = snaps[-1]
    assert snap["target_visible"][0]
    with EpisodeRenderer(sim.model, sim.ids, W, H, overlay=False) as r:
        calm = r.render(dict(snap, response=np.array([0])))[:, W:].astype(int)
        flee = r.render(dict(snap, response=np.array([2])))[:, W:].astype(int)
    row, col = _marker_pixel(cfg, sim, snap)
    assert 2 <= row < H - 2 and 2 <= col < W - 2
    win = (slice(row - 1, row + 2), slice(col - 1, col + 2))
    green = calm[..., 1] - calm[..., 0]
    assert green[win].mean() > np.median(green) + 30  # green calm disc, not ground or sky
    sky = calm[:3].reshape(-1, 3).mean(axis=0)
    assert np.abs(calm[win].reshape(-1, 3).mean(axis=0) - sky).max() > 40
    red = flee[..., 0] - flee[..., 1]
    assert red[win].mean() > 30 and red[win].mean() > np.median(red) + 30  # recoloured by response
    # Away from the marker the two renders agree.
    mask = np.ones((H, W), bool)
    mask[row - 6:row + 7, col - 6:col + 7] = False
    assert np.abs(calm - flee)[mask].max() <= 2


def test_write_video_roundtrip(frames, tmp_path):
    path = write_video(iter(frames), tmp_path / "sub" / "episode.mp4", fps=10)
    assert path.is_file() and path.stat().st_size > 0
    video = read_video(path)  # mediapy.read_video fails with imageio-ffmpeg's ffmpeg 9 (removed -vsync)
    assert video.shape == (STEPS, H, 2 * W, 3)
    assert np.abs(video.astype(int) - np.asarray(frames, dtype=int)).mean() < 8.0  # lossy, but the same


def test_write_video_errors(frames, tmp_path):
    with pytest.raises(ValueError, match=r"\.mp4"):
        write_video(frames, tmp_path / "episode.avi")
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "episode.mp4")


def test_renderer_rejects_odd_height(episode):
    _, sim, _ = episode
    with pytest.raises(ValueError, match="even"):
        EpisodeRenderer(sim.model, sim.ids, 64, 47)


def test_cli(renderer, tmp_path, capsys):
    from wildsim.eval import video

    out = tmp_path / "cli" / "ep.mp4"
    video.main(["--policy", "baseline", "--out", str(out), "--steps", "5", "--width", "64", "--height", "48"])
    assert out.is_file() and out.stat().st_size > 0
    assert "2 frames" in capsys.readouterr().out  # every 2nd of the 5 steps (default --every 2)
    with pytest.raises(SystemExit, match="no such run folder"):
        video.main(["--policy", "ppo", "--out", str(out)])
    with pytest.raises(SystemExit, match="mp4"):
        video.main(["--out", str(tmp_path / "ep.gif")])


def test_cli_writes_one_frame_as_a_png(renderer, tmp_path):
    # The README's picture: the frame of the last step, chase view | drone camera, the same pixels the video has there.
    from PIL import Image

    from wildsim.eval import video

    out = video.main(["--policy", "baseline", "--out", str(tmp_path / "still.png"), "--steps", "6", "--width", "64",
                      "--height", "48"])
    img = np.asarray(Image.open(out))
    assert img.shape == (48, 128, 3) and img.std() > 0
    cfg = resolve("paper-single")
    sim, snaps = record_episode(cfg, baselines.policy(cfg), seed=42, max_steps=6)
    with EpisodeRenderer(sim.model, sim.ids, 64, 48) as r:
        np.testing.assert_array_equal(r.render(snaps[-1]), img)


def test_cli_on_a_recorded_track(renderer, tracks_folder, tmp_path, capsys):
    from wildsim.eval import video

    out = tmp_path / "replay.mp4"
    video.main(["--animals", f"replay:{tracks_folder}:test", "--out", str(out), "--steps", "6", "--width", "64",
                "--height", "48"])
    assert read_video(out).shape == (3, 48, 128, 3) and "3 frames" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="unknown split 'dev'"):
        video.main(["--animals", f"replay:{tracks_folder}:dev", "--out", str(out)])


def test_dynamic_video_shows_the_tilting_drone(renderer, tmp_path, capsys):
    from wildsim.eval import video

    cfg = resolve("paper-single", fidelity="dynamic")
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    sim, snaps = record_episode(cfg, lambda obs: baselines.act(obs, layout), seed=42, max_steps=12)
    tilt = [np.degrees(np.arccos(1 - 2 * (s["drone_quat"][0, 1] ** 2 + s["drone_quat"][0, 2] ** 2))) for s in snaps]
    assert max(tilt) > 10.0  # the baseline's first manoeuvre tilts the airframe
    with EpisodeRenderer(sim.model, sim.ids, W, H, closeup=True) as r, \
            EpisodeRenderer(sim.model, sim.ids, W, H, closeup=False) as plain:
        a, b = r.render(snaps[-1]), plain.render(snaps[-1])
        inset = r.closeup.height, r.closeup.width
    assert a.shape == b.shape == (H, 2 * W, 3)
    corner = (slice(H - inset[0], H), slice(0, inset[1]))
    assert np.abs(a[corner].astype(int) - b[corner].astype(int)).mean() > 5  # the close-up is drawn there
    out = tmp_path / "dyn.mp4"
    video.main(["--fidelity", "dynamic", "--out", str(out), "--steps", "4", "--width", "64", "--height", "48"])
    assert read_video(out).shape[0] == 2
    with pytest.raises(SystemExit, match="config error"):
        video.main(["--out", str(out), "--set", "dynamics.tilt_max_deg=100"])


# ------------------------------------------------------------------------------------------------
# The overlay: boxes in the drone-camera panel, the top-down inset, the chase view's markers; defaults, progress.


def _near(img: np.ndarray, rgb, tol: int = 12) -> np.ndarray:
    return (np.abs(img.astype(int) - np.asarray(rgb, int)) <= tol).all(axis=-1)


@pytest.fixture(scope="module")
def overlay_frames(episode):
    """The last snapshot drawn with and without the overlay (after the episode's frames, so trails exist)."""
    _, sim, snaps = episode
    with EpisodeRenderer(sim.model, sim.ids, 320, 180, speed=6.0) as r:
        for s in snaps:
            shown = r.render(s)
        uv, depth = r.project_drone_camera(r.data.site_xpos[sim.ids.animal_center_site])
        inset, marks = r.inset_size, r.last_marks
    with EpisodeRenderer(sim.model, sim.ids, 320, 180, overlay=False) as r:
        raw = r.render(snaps[-1])
    return snaps[-1], shown, raw, uv[0], depth[0], inset, marks


def test_drone_camera_panel_boxes_the_animal(overlay_frames):
    from wildsim.view.render import box_colour

    snap, shown, raw, (u, v), depth, *_ = overlay_frames
    assert snap["target_visible"][0] and depth > 0 and 0 <= u < 320 and 0 <= v < 180
    panel, bare = shown[:, 320:], raw[:, 320:]
    win = (slice(max(int(v) - 40, 0), int(v) + 40), slice(max(int(u) - 40, 0), int(u) + 40))
    colour = box_colour(int(snap["response"][0]))
    boxed = _near(panel[win], colour).sum()
    assert boxed >= 4 * 2 * 7  # at least the outline of the smallest box (half size BOX_MIN_PX = 7 px)
    assert _near(bare[win], colour).sum() < boxed / 4  # the raw image has (almost) none of it
    # The box is round the animal: its outline pixels surround the projected centre.
    rows, cols = np.nonzero(_near(panel[win], colour))
    r0, c0 = win[0].start, win[1].start
    assert rows.min() + r0 < v < rows.max() + r0 and cols.min() + c0 < u < cols.max() + c0


def test_top_down_inset_shows_the_camera_footprint(overlay_frames):
    from wildsim.view.render import FOOTPRINT_RGBA, INSET_BG_RGBA

    snap, shown, raw, _, _, s, _ = overlay_frames
    region = (slice(2, 2 + s), slice(320 - s - 2, 318))
    assert np.abs(shown[region].astype(int) - raw[region].astype(int)).mean() > 20  # the inset is drawn there
    # Blended over the scene at alpha 220/255 and 200/255: the footprint is bluer than the inset's background.
    inset = shown[region].astype(int)
    blue = inset[..., 2] - inset[..., 1]
    assert FOOTPRINT_RGBA[2] - FOOTPRINT_RGBA[1] > 50 and INSET_BG_RGBA[2] - INSET_BG_RGBA[1] < 0
    # The drone sees its target, which is the inset's centre: the ground round it lies in the footprint.
    c = s // 2
    assert (blue[c - 12:c + 12, c - 12:c + 12] > 40).mean() > 0.3
    assert (blue > 40).mean() < 0.95  # ... and not the whole map


def test_chase_view_draws_markers_and_trails(overlay_frames):
    snap, shown, raw, *_, marks = overlay_frames
    left, bare = shown[:, :320].astype(int), raw[:, :320].astype(int)
    (u, v), ok = marks[0][0], marks[1][0]  # the drone's pixel in the chase view
    assert ok and 0 <= u < 320 and 40 <= v < 180  # below the text block and the inset (centre_y)
    win = (slice(max(int(v) - 15, 0), int(v) + 15), slice(max(int(u) - 15, 0), int(u) + 15))
    assert np.abs(left[win] - bare[win]).mean() > 10  # the stand-in drone, its altitude line and trail are drawn
    cyan = (left[..., 2] > 200) & (left[..., 1] > 150) & (left[..., 0] < 140)  # the drone's trail and rotors
    assert cyan.sum() > 10 and ((bare[..., 2] > 200) & (bare[..., 1] > 150) & (bare[..., 0] < 140)).sum() < 5


def test_chase_keeps_drone_and_target_in_view(episode):
    import mujoco

    from wildsim.view.render import _free_camera_axes, chase

    _, _, snaps = episode
    for snap in snaps[::5]:
        cam = mujoco.MjvCamera()
        cam.elevation = -30.0
        chase(cam, snap)
        fwd, right, up = _free_camera_axes(cam.azimuth, cam.elevation)
        eye = np.asarray(cam.lookat) - cam.distance * fwd
        t = np.tan(np.radians(45.0) / 2)
        for q in (snap["drone_pos"][0], snap["animal_pos"][0]):
            rel = q - eye
            z = rel @ fwd
            assert z > 0 and abs(rel @ right) <= 0.76 * z * t * 16 / 9 and abs(rel @ up) <= 0.76 * z * t
        # as close as that allows: 10 % nearer, one of them leaves the central 75 %
        near = np.asarray(cam.lookat) - 0.9 * cam.distance * fwd
        outside = [abs((q - near) @ up) > 0.75 * ((q - near) @ fwd) * t
                   or abs((q - near) @ right) > 0.75 * ((q - near) @ fwd) * t * 16 / 9
                   for q in (snap["drone_pos"][0], snap["animal_pos"][0])]
        assert any(outside) or cam.distance <= 6.0 / 0.9


def test_standoff_radius_is_where_the_disturbance_crosses_tau():
    from wildsim.config import DisturbanceConfig
    from wildsim.task import disturbance
    from wildsim.view.render import standoff_radius

    cfg = DisturbanceConfig()
    for h in (10.0, 30.0, 58.0):
        r = standoff_radius(h, cfg, 1.1, 0.5)
        d = [float(disturbance.pairwise(np.array([x, 0.0, h]), np.zeros(3), np.array([0.0, 1.0, 0.0]), cfg, 1.1))
             for x in (r, r + 1.0)]
        assert r > 0 and d[0] >= 0.5 > d[1]
    assert standoff_radius(400.0, cfg, 1.1, 0.5) == 0.0  # that high, nowhere above tau


def test_video_defaults_are_30_fps_every_second_step():
    from wildsim.eval import video

    args = video.parse_args([])
    assert args.fps == 30.0 and args.every == 2  # a 2048-step episode: 1024 frames, 34 s of video at x6


def test_cli_progress_bars_reach_their_totals(renderer, tmp_path, capsys):
    import re

    from wildsim.eval import video

    video.main(["--out", str(tmp_path / "p.mp4"), "--steps", "7", "--width", "64", "--height", "48"])
    out = capsys.readouterr()
    assert "3 frames" in out.out and "x6 real time" in out.out
    last = {name: re.findall(rf"{name}: +\d+%\|[^|]*\| *(\d+)/(\d+)", out.err)[-1] for name in ("rollout", "render")}
    assert last == {"rollout": ("7", "7"), "render": ("3", "3")}
