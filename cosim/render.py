"""Videos of episodes through highway-env's graphics, headless (off-screen pygame).

The road is a highway-env `Road` of `PolyLaneFixedWidth` lanes, one per lane span of the
ego's route (SUMO's lanes and internal junction lanes, from the route polyline), drawn with
`LaneGraphics` (ground coloured by the span's true friction at that moment, lane markings);
the ego and the traffic are highway-env `Vehicle`s drawn by `VehicleGraphics` at their SUMO
positions; a HUD prints t, e_y, delta, lambda, mu true / estimated and the V2X messages
accepted / rejected (this step and so far). The camera follows the ego. The analytic straight
road is one straight lane. World (x, y) of SUMO has y up; pygame's has y down: y -> -y,
heading -> -heading. Frames are a pure function of the run's data: the same run gives the
same frames.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")  # headless; "dummy" gives black frames
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import pygame  # noqa: E402
from highway_env.road.graphics import LaneGraphics, WorldSurface  # noqa: E402
from highway_env.road.lane import AbstractLane, LineType  # noqa: E402
from highway_env.vehicle.graphics import VehicleGraphics  # noqa: E402
from highway_env.vehicle.kinematics import Vehicle  # noqa: E402

FPS = 20
SIZE_PX = (640, 352)  # multiples of 16: the H.264 encoder takes them as they are
SCALING_PX_PER_M = 4.5
LANE_WIDTH_M = 3.5  # the nets' lanes (sumo_nets/*.net.xml)
BACKGROUND = (72, 110, 60)
HUD_BG = (20, 20, 20)
HUD_FG = (235, 235, 235)
ACCEPT = (90, 220, 90)
REJECT = (240, 80, 80)


def mu_colour(mu: float) -> tuple[int, int, int]:
    """Asphalt grey at mu >= 0.9, blue towards wet (0.5), pale cyan towards ice (<= 0.15)."""
    stops = [(0.15, (190, 235, 250)), (0.5, (40, 90, 170)), (0.9, (100, 100, 100))]
    if mu >= stops[-1][0]:
        return stops[-1][1]
    if mu <= stops[0][0]:
        return stops[0][1]
    for (m0, c0), (m1, c1) in zip(stops, stops[1:], strict=False):
        if mu <= m1:
            w = (mu - m0) / (m1 - m0)
            return tuple(int(round(a + w * (b - a))) for a, b in zip(c0, c1, strict=True))
    return stops[-1][1]


class RouteLane(AbstractLane):
    """A highway-env lane along a stretch of the route polyline, tabulated every ``ds_m``.

    highway-env's `PolyLaneFixedWidth` evaluates a spline per call (~250 µs); `LaneGraphics`
    asks for hundreds of points per frame, at longitudinal positions on a fixed 4.33 m stripe
    grid, so this lane interpolates a table and keeps the points it has computed.
    """

    def __init__(self, x_m: np.ndarray, y_m: np.ndarray, width_m: float, line_types, ds_m: float = 0.5) -> None:
        seg = np.hypot(np.diff(x_m), np.diff(y_m))
        s = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(s[-1])
        n = max(int(math.ceil(self.length / ds_m)), 1)
        self._ds = self.length / n
        grid = np.linspace(0.0, self.length, n + 1)
        self._x, self._y = np.interp(grid, s, x_m), np.interp(grid, s, y_m)
        h = np.arctan2(np.diff(self._y), np.diff(self._x))
        self._h = np.concatenate([h, h[-1:]])
        self._xy = np.column_stack([self._x, self._y])
        self._xl, self._yl, self._hl = self._x.tolist(), self._y.tolist(), self._h.tolist()
        self.width, self.line_types = width_m, line_types
        self.forbidden, self.speed_limit, self.priority = False, 20.0, 0
        self._memo: dict[tuple[float, float], np.ndarray] = {}

    def position(self, longitudinal: float, lateral: float) -> np.ndarray:
        key = (longitudinal, lateral)
        hit = self._memo.get(key)
        if hit is None:
            u = min(max(longitudinal, 0.0), self.length) / self._ds
            i = min(int(u), len(self._xl) - 2)
            w = u - i
            x = self._xl[i] + w * (self._xl[i + 1] - self._xl[i])
            y = self._yl[i] + w * (self._yl[i + 1] - self._yl[i])
            h = self._hl[i]
            hit = np.array([x - math.sin(h) * lateral, y + math.cos(h) * lateral])
            if len(self._memo) < 100_000:
                self._memo[key] = hit
        return hit

    def heading_at(self, longitudinal: float) -> float:
        u = min(max(longitudinal, 0.0), self.length) / self._ds
        return self._hl[min(int(u), len(self._hl) - 1)]

    def width_at(self, longitudinal: float) -> float:
        return self.width

    def local_coordinates(self, position: np.ndarray) -> tuple[float, float]:
        d = self._xy - np.asarray(position, dtype=float)
        i = int(np.argmin(np.einsum("ij,ij->i", d, d)))
        h = self._hl[i]
        dx, dy = -d[i]
        return i * self._ds + dx * math.cos(h) + dy * math.sin(h), -dx * math.sin(h) + dy * math.cos(h)

    def s_inside(self, lo: np.ndarray, hi: np.ndarray) -> tuple[float, float] | None:
        """The (first, last) tabulated s whose centre-line point lies in the box [lo, hi], or None."""
        inside = np.flatnonzero(np.all((self._xy >= lo) & (self._xy <= hi), axis=1))
        if len(inside) == 0:
            return None
        return float(inside[0] * self._ds), float(inside[-1] * self._ds)

    def to_config(self) -> dict:
        return {"class_name": type(self).__name__, "length": self.length, "width": self.width}


class RouteLaneGraphics(LaneGraphics):
    """highway-env's lane drawing over the visible stretch of a lane only.

    `LaneGraphics` draws 2 (w + h) / (4.33 m * scaling) stripes around the top-left corner of
    the view whatever the lane's length (~400 m of lane here, ~5 µs per point); these draw the
    same stripes and ground with the same calls, over the stripe positions that fall inside
    the lane and within the view's half-diagonal of its centre.
    """

    @classmethod
    def _window(cls, lane: RouteLane, surface: WorldSurface) -> np.ndarray:
        margin = lane.width + 3.0  # m: the lane's edges and a vehicle beyond them
        lo = surface.origin - margin
        hi = surface.origin + np.array(surface.get_size()) / surface.scaling + margin
        s_in = lane.s_inside(lo, hi)
        if s_in is None:
            return np.zeros(0)
        sp = cls.STRIPE_SPACING
        return np.arange(math.floor(s_in[0] / sp), math.ceil(s_in[1] / sp) + 1) * sp

    @classmethod
    def display(cls, lane: AbstractLane, surface: WorldSurface) -> None:
        starts = cls._window(lane, surface)
        if len(starts) == 0:
            return
        for side in range(2):
            if lane.line_types[side] == LineType.STRIPED:
                ends = starts + cls.STRIPE_LENGTH
            elif lane.line_types[side] == LineType.CONTINUOUS:
                ends = starts + cls.STRIPE_SPACING
            else:
                continue
            cls.draw_stripes(lane, surface, starts, ends, [(side - 0.5) * lane.width_at(s) for s in starts])

    @classmethod
    def draw_ground(cls, lane: AbstractLane, surface: WorldSurface, color, width: float, draw_surface=None) -> None:
        longis = np.unique(np.clip(cls._window(lane, surface), 0.0, lane.length))
        if len(longis) < 2:
            return
        left = [surface.vec2pix(lane.position(s, -width)) for s in longis]
        right = [surface.vec2pix(lane.position(s, width)) for s in longis[::-1]]
        pygame.draw.polygon(draw_surface or surface, color, left + right, 0)


@dataclass(frozen=True)
class RoadPicture:
    """The route as highway-env lanes: polyline points, arc lengths, lane spans (s0, s1)."""

    route_xy: np.ndarray  # (n, 2) SUMO frame
    route_s: np.ndarray  # (n,)
    span_s: np.ndarray  # (m, 2)

    @classmethod
    def straight(cls, length_m: float) -> RoadPicture:
        return cls(np.array([[0.0, 0.0], [length_m, 0.0]]), np.array([0.0, length_m]), np.array([[0.0, length_m]]))


class Renderer:
    """Draws frames of one road; `frame()` is everything that changes per step."""

    def __init__(self, road: RoadPicture, size_px: tuple[int, int] = SIZE_PX,
                 scaling: float = SCALING_PX_PER_M, front_bumper: bool = False) -> None:
        """`front_bumper`: positions are SUMO's (front bumper); highway-env draws a vehicle about its centre."""
        self._back_m = Vehicle.LENGTH / 2 if front_bumper else 0.0
        pygame.display.init()  # no pygame.init(): it opens audio too
        pygame.font.init()
        self.size = size_px
        self.surface = WorldSurface(size_px, 0, pygame.Surface(size_px))
        self.surface.scaling = scaling
        self.surface.centering_position = [0.3, 0.5]  # the ego left of centre: 100 m of road ahead
        self.font = pygame.font.Font(None, 20)
        self.lanes, self.boxes = [], []
        for s0, s1 in road.span_s:
            inside = (road.route_s > s0) & (road.route_s < s1)
            s = np.concatenate([[s0], road.route_s[inside], [s1]])
            x = np.interp(s, road.route_s, road.route_xy[:, 0])
            y = -np.interp(s, road.route_s, road.route_xy[:, 1])
            if len(s) < 2 or s1 - s0 < 1e-3:
                self.lanes.append(None)
                self.boxes.append(None)
                continue
            lane = RouteLane(x, y, LANE_WIDTH_M, (LineType.CONTINUOUS, LineType.CONTINUOUS))
            self.lanes.append(lane)
            self.boxes.append((x.min(), x.max(), y.min(), y.max()))
        self._ego = Vehicle(None, np.zeros(2), 0.0, 0.0)
        self._ego.color = VehicleGraphics.EGO_COLOR
        self._others: list[Vehicle] = []
        self._pixels = np.zeros((size_px[1], size_px[0], 4), dtype=np.uint8)

    def _visible(self, box, centre: np.ndarray) -> bool:
        half_w = self.size[0] / self.surface.scaling
        half_h = self.size[1] / self.surface.scaling
        x0, x1, y0, y1 = box
        return (x1 > centre[0] - half_w and x0 < centre[0] + half_w
                and y1 > centre[1] - half_h and y0 < centre[1] + half_h)

    def frame(self, ego_xy, ego_heading_rad: float, delta_rad: float, traffic_xyh: np.ndarray,
              span_mu: np.ndarray, hud: list[str], flash: tuple[int, int] = (0, 0)) -> np.ndarray:
        """One frame (h, w, 4) uint8, BGRX: a view of the surface, overwritten by the next call (copy to keep it).

        Positions in SUMO's frame (m, rad); `rgb()` gives an RGB copy.
        """
        surf = self.surface
        h = float(ego_heading_rad)
        centre = np.array([ego_xy[0] - self._back_m * math.cos(h), -(ego_xy[1] - self._back_m * math.sin(h))])
        surf.move_display_window_to(centre)
        surf.fill(BACKGROUND)
        drawn = []
        for lane, box, mu in zip(self.lanes, self.boxes, span_mu, strict=True):
            if lane is not None and self._visible(box, centre):
                RouteLaneGraphics.draw_ground(lane, surf, mu_colour(float(mu)), lane.width / 2)
                drawn.append(lane)
        for lane in drawn:
            RouteLaneGraphics.display(lane, surf)
        while len(self._others) < len(traffic_xyh):
            self._others.append(Vehicle(None, np.zeros(2), 0.0, 0.0))
        back = self._back_m
        for v, (x, y, h) in zip(self._others, traffic_xyh, strict=False):
            v.position = np.array([x - back * math.cos(h), -(y - back * math.sin(h))])
            v.heading = -float(h)
            v.color = VehicleGraphics.BLUE
            VehicleGraphics.display(v, surf, offscreen=True)
        ego = self._ego
        ego.position, ego.heading = centre, -float(ego_heading_rad)
        ego.action["steering"] = -float(delta_rad)
        VehicleGraphics.display(ego, surf, offscreen=True)
        self._hud(hud, flash)
        # the surface's own bytes (B, G, R, X per pixel) into one reused array: valid until the next frame
        buf = surf.get_buffer()  # locks the surface until released
        np.copyto(self._pixels, np.frombuffer(buf, dtype=np.uint8).reshape(self._pixels.shape))
        del buf
        return self._pixels

    @staticmethod
    def rgb(frame: np.ndarray) -> np.ndarray:
        """(h, w, 3) RGB of a `frame()` (BGRX)."""
        return np.ascontiguousarray(frame[:, :, 2::-1])

    def _hud(self, lines: list[str], flash: tuple[int, int]) -> None:
        surf = self.surface
        height = 6 + 18 * len(lines)
        pygame.draw.rect(surf, HUD_BG, (0, 0, 330, height))
        for i, line in enumerate(lines):
            surf.blit(self.font.render(line, True, HUD_FG), (8, 5 + 18 * i))
        accepted, rejected = flash
        if accepted:
            pygame.draw.circle(surf, ACCEPT, (316, 14), 7)
        if rejected:
            pygame.draw.circle(surf, REJECT, (316, 34), 7)

    def close(self) -> None:
        self._others.clear()


def hud_lines(t_s, e_y, delta, lam, mu_true, mu_est, acc_total, rej_total) -> list[str]:
    def num(v, fmt):
        return "-" if v is None or not math.isfinite(v) else format(v, fmt)

    return [f"t {t_s:6.2f} s   e_y {e_y:+.3f} m   delta {num(delta, '+.3f')} rad",
            f"lambda {num(lam, '5.2f')}   mu true {num(mu_true, '.2f')}  est {num(mu_est, '.2f')}",
            f"V2X accepted {acc_total}   rejected {rej_total}"]


# -- the World-v0 env's rgb_array mode -----------------------------------------------------------
def renderer_for_env(env) -> Renderer:
    road = env._road
    if hasattr(road, "route_geometry"):
        route = road.route_geometry()
        return _EnvRenderer(RoadPicture(np.asarray(route.points_m), np.asarray(route.s_m),
                                        np.array([(sp.s0_m, sp.s1_m) for sp in route.lanes])), front_bumper=True)
    return _EnvRenderer(RoadPicture.straight(env._steps * env._ds_m + 200.0))


class _EnvRenderer(Renderer):
    def __init__(self, road: RoadPicture, front_bumper: bool = False) -> None:
        super().__init__(road, front_bumper=front_bumper)
        self._acc = self._rej = 0

    def env_frame(self, env) -> np.ndarray:
        sample, x = env._sample, env._x
        trace = env._v2x.trace if env._v2x is not None else {}
        acc, rej = int(trace.get("v2x_accepted", 0)), int(trace.get("v2x_rejected", 0))
        self._acc, self._rej = self._acc + acc, self._rej + rej
        road = getattr(env._road, "road", env._road)  # under the V2X world side
        if hasattr(road, "bridge"):
            route, last = road.bridge.route, road.last
            xy, heading = (last.x_m, last.y_m), float(route.heading_at(last.s_m)) + float(x[1])
            around = last.traffic + last.behind
            traffic = np.array([(v.x_m, v.y_m, route.heading_at(v.s_m)) for v in around]).reshape(-1, 3)
            mu = road.bridge.span_frictions()
        else:
            xy, heading, traffic, mu = (sample.s_m, float(x[0])), float(x[1]), np.zeros((0, 3)), [sample.mu_true]
        friction = env._friction
        hud = hud_lines(self_t(env), float(x[0]), env.last_delta, float("nan"), sample.mu_true,
                        friction.mu if friction is not None else float("nan"), self._acc, self._rej)
        return self.rgb(self.frame(xy, heading, env.last_delta, traffic, np.atleast_1d(mu), hud, (acc, rej)))


def self_t(env) -> float:
    return env._k * env.scenario.dt_s


# -- writing videos ------------------------------------------------------------------------------
def write_mp4(path: Path, frames, fps: int = FPS) -> int:
    """H.264 MP4 (yuv420p, one thread, bit-exact flags: the same frames give the same bytes). Returns frames written."""
    import imageio_ffmpeg

    writer = imageio_ffmpeg.write_frames(str(path), SIZE_PX, fps=fps, codec="libx264", quality=None, pix_fmt_in="bgra",
                                         macro_block_size=16, ffmpeg_log_level="error",
                                         output_params=["-threads", "1", "-crf", "23", "-preset", "veryfast",
                                                        "-fflags", "+bitexact", "-flags:v", "+bitexact",
                                                        "-map_metadata", "-1"])
    writer.send(None)
    n = 0
    for f in frames:
        writer.send(np.ascontiguousarray(f))
        n += 1
    writer.close()
    return n


def write_gif(path: Path, frames, fps: int = FPS, every: int = 2, scale: int = 2) -> int:
    """Half-size, half-rate GIF (Pillow; the palette of each frame is its own)."""
    from PIL import Image

    images = [Image.fromarray(Renderer.rgb(f[::scale, ::scale])).convert("P", palette=Image.ADAPTIVE)
              for i, f in enumerate(frames) if i % every == 0]  # converted as they come: views are fine
    if not images:
        return 0
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 * every / fps), loop=0,
                   optimize=False)
    return len(images)
