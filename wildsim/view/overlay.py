"""What ``render.EpisodeRenderer`` draws over MuJoCo's images, from a snapshot alone (the simulator is never touched).

* Chase-view markers (``add_geom``, ``add_line``, ``add_polyline``, ``add_airframe``): extra geoms added to the
  ``mujoco.MjvScene`` MuJoCo just built for the chase camera. Rendering only: the model and data are not changed,
  and the drone camera's scene, built afresh, has none of them.
* The 2-D overlay: small RGBA sprites drawn with Pillow and alpha-blended into the frame with numpy (``Sprites``; no
  full-frame PIL round trip, constant sprites cached), the text block (``text_block``), the boxes round the animals
  in the drone-camera panel (``draw_boxes``) and the top-down inset map (``inset_map``).
"""

from __future__ import annotations

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from wildsim.task.movement import RESPONSE_NAMES

# Marker disc colours by response state (calm, avoid, flee), RGBA.
RESPONSE_RGBA = np.array([
    [0.15, 0.85, 0.2, 0.6],  # calm: green
    [1.0, 0.55, 0.0, 0.7],  # avoid: orange
    [0.95, 0.1, 0.1, 0.8],  # flee: red
])

DRONE_TRAIL_RGBA = (0.2, 0.85, 1.0, 0.9)  # cyan
ANIMAL_TRAIL_RGBA = (1.0, 0.9, 0.2, 0.9)  # yellow
BOX_MIN_PX = 7.0  # smallest half size of the boxes round the animals in the drone-camera panel, px
BOX_HIDDEN_RGB = (170, 170, 170)  # box of an animal in the image that the drone does not see
STANDOFF_RGB = (255, 150, 30)  # the avoid ring of the top-down inset
INSET_BG_RGBA = (28, 40, 28, 200)
FOOTPRINT_RGBA = (70, 130, 230, 220)
INSET_EXTENTS_M = (50, 75, 100, 150, 200, 300, 400, 600, 800, 1200, 1600, 2400, 3200, 4800)  # half widths, m


def rgb255(rgba) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in rgba[:3])


def box_colour(response: int) -> tuple[int, int, int]:
    """RGB of an animal's box and dot: its response colour (calm green, avoid orange, flee red), brightened."""
    rgb = np.minimum(RESPONSE_RGBA[int(np.clip(response, 0, 2))][:3] * 255 + 40, 255)
    return tuple(int(c) for c in rgb)


def font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


# ------------------------------------------------------------------------------------------------
# Chase-view markers.


def add_geom(scn: mujoco.MjvScene, kind, size, pos, mat, rgba):
    """One decor geom appended to ``scn`` (None when the scene is full)."""
    if scn.ngeom >= scn.maxgeom:
        return None
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, kind, np.asarray(size, np.float64), np.asarray(pos, np.float64),
                        np.asarray(mat, np.float64).reshape(9), np.asarray(rgba, np.float32))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scn.ngeom += 1
    return g


def add_line(scn: mujoco.MjvScene, a, b, rgba, width: float = 2.0) -> None:
    g = add_geom(scn, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3), rgba)
    if g is not None:
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_LINE, width, np.asarray(a, np.float64),
                             np.asarray(b, np.float64))


def add_polyline(scn: mujoco.MjvScene, pts: np.ndarray, rgba, width: float = 2.0, most: int = 400) -> None:
    """Points (N, 3) joined by lines, thinned to at most ``most`` points."""
    pts = pts[:: max(1, -(-len(pts) // most))] if len(pts) > most else pts
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        add_line(scn, a, b, rgba, width)


def add_airframe(scn: mujoco.MjvScene, p: np.ndarray, q: np.ndarray, r: float) -> None:
    """A stand-in quadrotor of radius ``r`` m at ``p`` with attitude ``q`` (w, x, y, z): two crossed arms,
    four rotor discs and a red nose on the +x (camera) side."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, q)
    rot = rot.reshape(3, 3)
    for ang in (np.pi / 4, -np.pi / 4):
        c, s = np.cos(ang), np.sin(ang)
        arm = rot @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        add_geom(scn, mujoco.mjtGeom.mjGEOM_BOX, [0.75 * r, 0.06 * r, 0.04 * r], p, arm, (0.12, 0.12, 0.14, 1.0))
        for sign in (1.0, -1.0):
            tip = p + arm @ [sign * 0.75 * r, 0.0, 0.06 * r]
            add_geom(scn, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.3 * r, 0.3 * r, 0.015 * r], tip, rot,
                     DRONE_TRAIL_RGBA[:3] + (0.8,))
    add_geom(scn, mujoco.mjtGeom.mjGEOM_BOX, [0.22 * r, 0.16 * r, 0.09 * r], p, rot, (0.9, 0.9, 0.95, 1.0))
    add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, [0.1 * r] * 3, p + rot @ [0.25 * r, 0.0, 0.0], rot,
             (1.0, 0.15, 0.1, 1.0))


# ------------------------------------------------------------------------------------------------
# The 2-D overlay.


class Sprites:
    """Text sprites for frames ``height`` pixels high (two font sizes), cached by content, and their blending."""

    def __init__(self, height: int):
        self.font, self.line_h = font(max(9, height // 26)), max(9, height // 26) + 2
        self.small, self.small_h = font(max(8, height // 34)), max(8, height // 34) + 2
        self._cache: dict = {}

    def sprite(self, key, draw_fn, size) -> np.ndarray:
        """The RGBA sprite ``key`` of ``size`` (w, h) px, drawn by ``draw_fn(ImageDraw)`` on first use."""
        spr = self._cache.get(key)
        if spr is None:
            img = Image.new("RGBA", (max(1, int(size[0])), max(1, int(size[1]))), (0, 0, 0, 0))
            draw_fn(ImageDraw.Draw(img))
            spr = np.asarray(img)
            if len(self._cache) > 512:
                self._cache.clear()
            self._cache[key] = spr
        return spr

    def text(self, text: str, fill=(255, 255, 255, 255), box: int | None = 140, small: bool = False) -> np.ndarray:
        """A line of text, optionally on a translucent dark box (``box``: its alpha)."""
        f, lh = (self.small, self.small_h) if small else (self.font, self.line_h)
        tw = int(np.ceil(f.getlength(text))) + 8

        def draw(d):
            if box:
                d.rectangle([0, 0, tw, lh + 2], fill=(0, 0, 0, box))
            d.text((4, 1), text, fill=fill, font=f)

        return self.sprite(("text", text, fill, box, small), draw, (tw, lh + 2))

    @staticmethod
    def blit(frame: np.ndarray, rgba: np.ndarray, x: int, y: int) -> None:
        """Alpha-blend an RGBA sprite into ``frame`` with its top-left corner at (x, y), clipped."""
        h, w = rgba.shape[:2]
        x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, frame.shape[1]), min(y + h, frame.shape[0])
        if x1 <= x0 or y1 <= y0:
            return
        src = rgba[y0 - y:y1 - y, x0 - x:x1 - x]
        a = src[..., 3:4].astype(np.uint16)
        dst = frame[y0:y1, x0:x1]
        dst[:] = ((src[..., :3] * a + dst * (255 - a) + 127) // 255).astype(np.uint8)


WHITE = (255, 255, 255, 255)


def text_block(snap: dict, speed: float | None) -> list[tuple[str, tuple[int, int, int, int]]]:
    """The text block's lines (text, RGBA): time, step and playback speed, reward, per drone the distance to its
    target (3-D and horizontal), the altitude and whether it sees it, per animal the disturbance and response, and
    in dynamic fidelity each airframe's tilt and gimbal turn."""
    n_d = len(snap["drone_pos"])
    rew = snap["reward"]
    head = f"t {snap['time']:.1f} s  step {snap['step']}"
    if speed is not None:
        head += f"  (x{speed:.3g} speed)"
    lines = [(head, WHITE), ("reward -" if not np.isfinite(rew) else f"reward {rew:+.3f}", WHITE)]
    for k in range(n_d):
        j = int(snap["target"][k])
        rel = np.asarray(snap["drone_pos"][k], float) - np.asarray(snap["animal_pos"][j], float)
        seen = "sees it" if snap["target_visible"][k] else "does not see it"
        lines.append((f"drone{k} -> animal{j}: {np.linalg.norm(rel):.1f} m ({np.hypot(rel[0], rel[1]):.1f} m "
                      f"horiz.)", WHITE))
        alt = float(snap["drone_pos"][k][2] - snap.get("drone_ground", np.zeros(n_d))[k])
        if snap.get("partial"):
            seen += f", {snap['visible_fraction'][k][j]:.0%} of it visible"
        lines.append((f"  altitude {alt:.1f} m above the ground, {seen}" if snap.get("partial") else
                      f"  altitude {alt:.1f} m, {seen}",
                      (160, 255, 170, 255) if snap["target_visible"][k] else (255, 190, 190, 255)))
    for j, (dist, resp) in enumerate(zip(snap["disturbance"], snap["response"], strict=True)):
        ds = "-" if not np.isfinite(dist) else f"{dist:.2f}"
        rgb = np.minimum(RESPONSE_RGBA[int(resp)][:3] * 255 + 60, 255).astype(int)
        lines.append((f"animal{j}: disturbance {ds}, {RESPONSE_NAMES[int(resp)]}", (*(int(c) for c in rgb), 255)))
    q = np.asarray(snap["drone_quat"])
    tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1.0, 1.0)))
    if np.any(tilt > 0.05):  # dynamic fidelity: the airframe's tilt and the gimbal's turn
        gimbal = np.degrees(np.asarray(snap.get("gimbal", np.zeros(n_d))))
        for k in range(n_d):
            lines.append((f"drone{k} tilt {tilt[k]:4.1f} deg, gimbal {gimbal[k]:+5.1f} deg", (200, 220, 255, 255)))
    return lines


def draw_boxes(panel: np.ndarray, snap: dict, drone: int, uv: np.ndarray, depth: np.ndarray, focal_px: float,
               animal_radius: np.ndarray, sprites: Sprites) -> None:
    """Draw into the drone-camera ``panel`` (H, W, 3) a box round each animal in front of the camera, with its name
    and distance: solid in its response colour while the drone sees it, grey and dashed while out of range or
    hidden. ``uv`` (A, 2) and ``depth`` (A,): the animals' centres in the panel, px, and along the view, m;
    ``focal_px``: the camera's focal length, px; ``animal_radius`` (A,) m."""
    height, width = panel.shape[:2]
    dist = np.linalg.norm(np.asarray(snap["animal_pos"], float) - np.asarray(snap["drone_pos"][drone], float), axis=1)
    img = Image.fromarray(panel)
    d = ImageDraw.Draw(img)
    drawn = False
    for j, ((u, v), z) in enumerate(zip(uv, depth, strict=True)):
        half = max(BOX_MIN_PX, height / 36.0, 1.6 * focal_px * float(animal_radius[j]) / max(z, 1e-6))
        if z <= 0.0 or not (-half < u < width + half and -half < v < height + half):
            continue
        seen = bool(snap["visible"][drone][j])
        col = box_colour(int(snap["response"][j])) if seen else BOX_HIDDEN_RGB
        x0, y0, x1, y1 = u - half, v - half, u + half, v + half
        if seen:
            d.rectangle([x0, y0, x1, y1], outline=col, width=2)
        else:  # dashed: in the image, not seen (out of range or hidden)
            for a, b in ((x0, x1), (y0, y1)):
                for t0 in np.arange(a, b, 8.0):
                    t1 = min(t0 + 4.0, b)
                    if a == x0:
                        d.line([t0, y0, t1, y0], fill=col, width=2)
                        d.line([t0, y1, t1, y1], fill=col, width=2)
                    else:
                        d.line([x0, t0, x0, t1], fill=col, width=2)
                        d.line([x1, t0, x1, t1], fill=col, width=2)
        label = f"animal{j} {dist[j]:.0f} m" + ("" if seen else " (not seen)")
        d.text((x0, max(0.0, y0 - sprites.small_h - 1)), label, fill=col, font=sprites.small)
        drawn = True
    if drawn:
        panel[:] = np.asarray(img)


def inset_extent(need: float, current: float | None) -> float:
    """The inset's half width, m: kept while it holds ``need`` m without wasting more than about half of it,
    else the smallest of ``INSET_EXTENTS_M`` that holds it (so the map does not zoom every frame)."""
    if current is None or need > current or need < 0.45 * current:
        return next((x for x in INSET_EXTENTS_M if x >= need), need)
    return current


def inset_map(snap: dict, drone: int, size: int, half: float, trail, sprites: Sprites) -> np.ndarray:
    """The top-down map (RGBA, ``size`` square, ``half`` m from its centre to its edge): north up, centred on the
    target of ``drone``; the camera's footprint on the ground (blue: the sensing model's field of view and range),
    the avoid ring (orange), the trails (``trail``: (time, drone_pos (D, 3), animal_pos (A, 3)) of the frames
    drawn), the drones (triangles along their camera headings) and the animals."""
    from wildsim.sensing.line_of_sight import view

    s, k = size, drone
    dp, ap = np.asarray(snap["drone_pos"], float), np.asarray(snap["animal_pos"], float)
    centre = ap[int(snap["target"][k])]
    ring = float(snap.get("standoff_m", np.zeros(len(dp)))[k])
    px_per_m = 0.5 * s / half

    def to_px(xy):
        xy = np.asarray(xy, float)
        return np.stack([(xy[..., 0] - centre[0]) * px_per_m + s / 2, s / 2 - (xy[..., 1] - centre[1]) * px_per_m],
                        -1)

    # The camera footprint on the ground at the target's height: the sensing model's field-of-view and range
    # test (wildsim.sensing.line_of_sight.view) on a grid of ground points.
    n = max(8, s // 2)
    g = (np.arange(n) + 0.5) / n * 2.0 * half - half
    gx, gy = np.meshgrid(centre[0] + g, centre[1] - g)  # rows run north to south
    pts = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, centre[2])], -1)
    half_h = np.radians(np.asarray(snap["hfov_deg"], float)[k:k + 1] / 2.0)
    half_v = np.radians(np.asarray(snap["vfov_deg"], float)[k:k + 1] / 2.0)
    seen = view(dp[None, k:k + 1], np.asarray(snap["camera_axes"], float)[None, k:k + 1], pts[None],
                half_h, half_v, np.asarray(snap["view_range"], float)[k:k + 1]).in_fov[0, 0].reshape(n, n)
    cell = (np.arange(s) * n) // s  # the grid cell under each inset pixel
    seen = seen[cell][:, cell]
    arr = np.empty((s, s, 4), np.uint8)
    arr[:] = INSET_BG_RGBA
    arr[seen] = FOOTPRINT_RGBA
    img = Image.fromarray(arr, "RGBA")
    d = ImageDraw.Draw(img)
    d.rectangle([0, 0, s - 1, s - 1], outline=(255, 255, 255, 200))
    c = s / 2
    if ring > 0.0:
        rp = max(ring * px_per_m, 6.0)
        d.ellipse([c - rp, c - rp, c + rp, c + rp], outline=STANDOFF_RGB + (255,), width=2)
    if len(trail) > 1:
        d_tr = to_px(np.stack([p for _, p, _ in trail])[..., :2])
        a_tr = to_px(np.stack([q for _, _, q in trail])[..., :2])
        for j in range(a_tr.shape[1]):
            d.line([tuple(x) for x in a_tr[:, j]], fill=rgb255(ANIMAL_TRAIL_RGBA) + (255,), width=1)
        for i in range(d_tr.shape[1]):
            d.line([tuple(x) for x in d_tr[:, i]], fill=rgb255(DRONE_TRAIL_RGBA) + (255,), width=1)
    for j, (u, v) in enumerate(to_px(ap[:, :2])):
        r = 4 if j == int(snap["target"][k]) else 3
        d.ellipse([u - r, v - r, u + r, v + r], fill=box_colour(int(snap["response"][j])) + (255,),
                  outline=(0, 0, 0, 255))
    for i, (u, v) in enumerate(to_px(dp[:, :2])):
        yaw, r = float(snap["drone_yaw"][i]), 7.0 if i == k else 5.0
        tri = [(u + r * np.cos(yaw), v - r * np.sin(yaw)),
               (u + 0.6 * r * np.cos(yaw + 2.4), v - 0.6 * r * np.sin(yaw + 2.4)),
               (u + 0.6 * r * np.cos(yaw - 2.4), v - 0.6 * r * np.sin(yaw - 2.4))]
        d.polygon(tri, fill=(255, 255, 255, 255) if i == k else (190, 190, 190, 255), outline=(0, 0, 0, 255))
    small, sh = sprites.small, sprites.small_h
    d.text((3, 1), f"top-down, N up, {2 * half:.0f} m across", fill=(255, 255, 255, 255), font=small)
    d.text((3, s - 2 * sh - 1), "blue: camera view", fill=(140, 180, 255, 255), font=small)
    d.text((3, s - sh - 1), f"orange: avoid ring {ring:.0f} m", fill=STANDOFF_RGB + (255,), font=small)
    return np.asarray(img)
