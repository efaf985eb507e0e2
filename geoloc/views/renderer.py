"""Street-level equirectangular panoramas of a World's locations: the query side of the task.

``PanoramaRenderer(world, cfg)`` builds the scene once (``geoloc.views.scene``) and then renders
location row i with ``render(i)`` (an (H, W, 3) uint8 array) or ``render_jpeg(i)`` (JPEG bytes),
in the conventions of ``docs/architecture.md``: the heading at the centre column, azimuth growing
to the right, row 0 looking straight up; the camera ``camera_height_m`` above the street.

Per panorama, in order: the camera pose (the location plus heading and position noise), the
things near it (walls, parked cars, trees, the pedestrians of this panorama), one ray per column
against them (``geoloc.views.raycast``), the light and sky (``geoloc.views.sky``), materials and
shading (``geoloc.views.appearance``), distance haze, exposure, lens blur and sensor noise.

Deterministic per (seed, location): the panorama's random draws come from
``SeedSequence([seed, i]).spawn(4)`` (pose, pedestrians, light, sensor), and everything several
panoramas share is keyed by identity. Single-threaded numpy and Pillow inside; fork-friendly
(one renderer per process; ``prepare_ground`` builds the ground raster around a set of
locations before forking so the workers share it).
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageFilter

from geoloc.views import solids as sk
from geoloc.views.appearance import SolidLooks, Textures, shade_ground, shade_solids, solid_looks
from geoloc.views.camera import Camera, row_elevation
from geoloc.views.config import ViewsConfig
from geoloc.views.ground import BACKGROUND, WATER
from geoloc.views.raycast import Hits, Trace, circle_hits, column_directions, compose, ground_distance, segment_hits
from geoloc.views.scene import Scene
from geoloc.views.sky import Conditions, draw_conditions, sky_colour
from geoloc.views.solids import Circles
from geoloc.views.textures import fractal_noise, sample
from geoloc.world.world import World

POSE, PEOPLE, LIGHT, SENSOR = range(4)
TEXTURE_STREAM = 2**31 - 1  # the renderer's shared textures: SeedSequence([seed, TEXTURE_STREAM])


@dataclass
class View:
    """One traced view: the ``trace``, and for its K hits the ``kind`` (K,) and ``looks`` (K,) of
    their solids; ``directions`` (W, 2) the columns' ray directions (east, north)."""

    trace: Trace
    kind: np.ndarray
    looks: SolidLooks
    directions: np.ndarray


class PanoramaRenderer:
    """Renders the locations of one World (see the module docstring).

    ``cfg`` is the ``views`` config node (``conf/views/default.yaml``), a mapping, or a ViewsConfig.
    """

    def __init__(self, world: World, cfg=None) -> None:
        self.cfg = ViewsConfig.from_cfg(cfg)
        self.world = world
        self.scene = Scene(world, self.cfg)
        c = self.cfg
        self.width, self.height = c.width, c.height
        self.elevation = np.deg2rad(row_elevation(c.height))
        self.tan_elevation = np.tan(self.elevation)
        self.ground_d = ground_distance(c.height, c.camera_height_m)
        rng = np.random.default_rng(np.random.SeedSequence([c.seed, TEXTURE_STREAM]))
        self.textures = Textures(
            fine=fractal_noise(256, 1.2, rng), coarse=fractal_noise(256, 2.2, rng),
            clouds=fractal_noise(512, 2.6, rng), leaves=fractal_noise(256, 0.9, rng),
            table=rng.random(4096).astype(np.float32), ground_texel_m=max(0.03, 0.09 * 448.0 / c.width),
        )
        # Sensor noise: a bank of normals (int16 grey levels) cut at a random offset per panorama.
        noise = rng.standard_normal((2 * c.height, 2 * c.width, 3)) * (c.appearance.sensor_noise * 255.0)
        self.noise_bank = np.round(noise).astype(np.int16)
        # Row and column of each pixel in the column-major order of a Trace (pixel = c * H + r).
        self.rows = np.tile(np.arange(c.height, dtype=np.intp), c.width)
        self.cols = np.repeat(np.arange(c.width, dtype=np.intp), c.height)
        self.elevation32 = self.elevation.astype(np.float32)
        self.column_offset = (np.arange(c.width) + 0.5) / c.width * 360.0 - 180.0  # azimuth from the heading
        self.tan_elevation32 = self.tan_elevation.astype(np.float32)

    # --- poses -------------------------------------------------------------------------------
    def streams(self, i: int) -> list[np.random.Generator]:
        """The four random streams of location i: pose, pedestrians, light, sensor."""
        return [np.random.default_rng(s) for s in np.random.SeedSequence([self.cfg.seed, int(i)]).spawn(4)]

    def exact_camera(self, i: int) -> Camera:
        """The camera at location i without pose noise."""
        loc = self.world.locations
        if not 0 <= i < len(loc):
            raise IndexError(f"location {i} outside 0..{len(loc) - 1} of world {self.world.city!r}")
        return Camera(float(loc.xy[i, 0]), float(loc.xy[i, 1]), self.cfg.camera_height_m, float(loc.heading[i]))

    def camera(self, i: int, rng: np.random.Generator | None = None) -> Camera:
        """The camera of location i: in its lane (``lane_offset_m`` to the right of the heading, where
        a survey car drives, not on the mapped centre line), with heading and position noise."""
        exact = self.exact_camera(i)
        rng = rng if rng is not None else self.streams(i)[POSE]
        d = rng.standard_normal(3)
        gap = self.cfg.gap
        h = np.deg2rad(exact.heading)
        x = exact.x + gap.lane_offset_m * np.cos(h) + gap.position_noise_m * d[0]
        y = exact.y - gap.lane_offset_m * np.sin(h) + gap.position_noise_m * d[1]
        heading = float(np.mod(exact.heading + gap.heading_noise_deg * d[2], 360.0))
        return Camera(float(x), float(y), exact.height, heading)

    def prepare_ground(self, indices: np.ndarray | None = None) -> None:
        """Build the ground raster around locations (all when None): before forking, to share it."""
        xy = self.world.locations.xy if indices is None else self.world.locations.xy[np.asarray(indices)]
        if len(xy):
            gap = self.cfg.gap
            reach = self.cfg.ground_range_m + gap.lane_offset_m + 4.0 * gap.position_noise_m + 1.0
            self.scene.ground.prepare(xy, reach)

    # --- rendering ---------------------------------------------------------------------------
    def trace(self, i: int) -> Trace:
        """What every pixel of location i's panorama sees (with the configured noise)."""
        rngs = self.streams(i)
        return self.trace_view(self.camera(i, rngs[POSE]), rngs[PEOPLE]).trace

    def render(self, i: int) -> np.ndarray:
        """The panorama of location row i. -> (H, W, 3) uint8."""
        rngs = self.streams(i)
        return self.render_view(self.camera(i, rngs[POSE]), rngs[PEOPLE], rngs[LIGHT], rngs[SENSOR])

    def render_jpeg(self, i: int) -> bytes:
        """The panorama of location row i as JPEG bytes (``jpeg_quality``)."""
        buf = io.BytesIO()
        Image.fromarray(self.render(i)).save(buf, format="JPEG", quality=self.cfg.jpeg_quality)
        return buf.getvalue()

    def trace_view(self, cam: Camera, people: np.random.Generator | None) -> View:
        """Trace from any camera. ``people``: the pedestrian stream (None: no pedestrians)."""
        c = self.cfg
        self.scene.ground.prepare(np.array([[cam.x, cam.y]]), c.ground_range_m)
        walls, cars, trees = self.scene.nearby(cam.x, cam.y)
        people_circles, people_keys = Circles(), np.zeros(0, np.uint64)
        if people is not None:
            people_circles, people_keys = self.scene.pedestrians.near(
                np.array([cam.x, cam.y]), c.object_range_m, people, first_solid=self.scene.num_static)
        origin = np.array([cam.x, cam.y])
        dirs = column_directions(self.width, cam.heading)
        parts = []
        for segs, reach in ((walls, c.view_range_m), (cars, c.object_range_m)):
            if len(segs):
                parts.append(segment_hits(segs.a - origin, segs.b - origin, segs.z_lo, segs.z_hi, segs.solid, segs.u0,
                                          self.width, cam.heading, dirs, reach))
        circles = Circles.concatenate([trees, people_circles])
        if len(circles):
            parts.append(circle_hits(circles.center - origin, circles.radius, circles.z_lo, circles.z_hi,
                                     circles.ellipsoid, circles.solid, self.width, cam.heading, dirs,
                                     c.object_range_m))
        hits = Hits.concatenate(parts)
        kind, looks = self._solid_info(hits.solid, people_keys)
        self._ragged_treeline(hits, kind)
        return View(compose(hits, self.width, self.height, cam.height), kind, looks, dirs)

    def _solid_info(self, solid: np.ndarray, people_keys: np.ndarray) -> tuple[np.ndarray, SolidLooks]:
        """Kinds (K,) and looks (K,) of the solids of K hits (static ones, then this view's people)."""
        n = self.scene.num_static
        dynamic = solid >= n
        kind = np.empty(solid.shape[0], np.uint8)
        kind[~dynamic] = self.scene.kind[solid[~dynamic]]
        kind[dynamic] = sk.PEDESTRIAN
        looks = self.scene.looks.take(np.where(dynamic, 0, solid))
        if np.any(dynamic):
            people = solid_looks(np.full(people_keys.shape[0], sk.PEDESTRIAN, np.uint8), people_keys, self.cfg.seed)
            rows = solid[dynamic] - n
            for name in SolidLooks.__dataclass_fields__:
                getattr(looks, name)[dynamic] = getattr(people, name)[rows]
        return kind, looks

    def _ragged_treeline(self, hits: Hits, kind: np.ndarray) -> None:
        line = np.flatnonzero(kind == sk.TREELINE)
        if line.size:
            v = sample(self.textures.coarse, hits.u[line] / 1.5, hits.solid[line] * 3.0, 1.0)
            hits.z_hi[line] = hits.z_hi[line] * (0.55 + 0.7 * v)

    def render_view(self, cam: Camera, people: np.random.Generator | None, light: np.random.Generator,
                    sensor: np.random.Generator) -> np.ndarray:
        """Render from any camera with explicit streams. -> (H, W, 3) uint8."""
        c, H, W = self.cfg, self.height, self.width
        cond = draw_conditions(light, c.appearance, self.scene.latitude)
        view = self.trace_view(cam, people)
        trace, kind, looks, dirs = view.trace, view.kind, view.looks, view.directions
        hits = trace.hits
        hit, depth = trace.hit_cm, trace.depth_cm
        rows, cols = self.rows, self.cols
        image = np.empty(W * H, np.uint32)  # packed RGBA, column-major like the trace
        gain = np.float32(cond.exposure * 255.0)
        finite = np.isfinite(depth)
        sky = None

        haze = cond.haze.astype(np.float32)[None, :]
        fog_scale = np.float32(-1.0 / cond.visibility_m)

        p = np.flatnonzero(hit >= 0)
        if p.size:
            k = hit[p].astype(np.intp)
            r = rows[p]
            d = depth[p]
            z = np.float32(cam.height) + d * self.tan_elevation32[r]
            colour = shade_solids(
                kind, looks, hits.solid, hits.u, hits.nx, hits.ny, hits.back, hits.z_hi, hits.z_lo,
                k, z, d, self.elevation32[r], cond, self.textures,
            )
            colour += (haze - colour) * (1.0 - np.exp(d * fog_scale))[:, None]
            image[p] = _quantise(colour, gain)
        gp = np.flatnonzero((hit < 0) & finite)
        if gp.size:
            d = depth[gp]
            gx, gy, material = self._ground_points(cam, dirs, gp, d)
            reflection = np.zeros((gp.shape[0], 3), np.float32)
            water = np.flatnonzero(material == WATER)
            if water.size:
                w = gp[water]
                sky = self._sky_dome(cam, cond) if sky is None else sky
                reflection[water] = self._sky_lookup(sky, H - 1 - rows[w], cols[w], cam.heading)
            colour = shade_ground(material, gx, gy, d, reflection, cond, self.textures)
            colour += (haze - colour) * (1.0 - np.exp(d * fog_scale))[:, None]
            image[gp] = _quantise(colour, gain)
        sp = np.flatnonzero(~finite)
        if sp.size:
            sky = self._sky_dome(cam, cond) if sky is None else sky
            image[sp] = _quantise(self._sky_lookup(sky, rows[sp], cols[sp], cam.heading), gain)
        # Column-major packed (W, H) to the panorama's (H, W, 3).
        rgb = image.view(np.uint8).reshape(W, H, 4)[:, :, :3].transpose(1, 0, 2)
        return self._camera_effects(np.ascontiguousarray(rgb), cond, sensor)

    def _sky_dome(self, cam: Camera, cond: Conditions) -> np.ndarray:
        """The upper hemisphere at half resolution, on a grid fixed to north (so it turns exactly with
        the heading): (ceil(H / 4), W / 2, 3) float32, row i = rows 2i, 2i + 1, column j = bearings
        [j, j + 1) * 720 / W degrees."""
        H, W = self.height, self.width
        n_rows = (H // 2 + 1) // 2
        elevation = np.deg2rad(90.0 - (2.0 * np.arange(n_rows) + 1.0) / H * 180.0).astype(np.float32)
        bearing = np.deg2rad((np.arange(W // 2) + 0.5) * 720.0 / W).astype(np.float32)
        el, az = np.meshgrid(elevation, bearing, indexing="ij")
        colour = sky_colour(el.ravel(), az.ravel(), cond, np.array([cam.x, cam.y]), self.textures.clouds)
        return colour.reshape(n_rows, W // 2, 3)

    def _sky_lookup(self, sky: np.ndarray, rows: np.ndarray, cols: np.ndarray, heading: float) -> np.ndarray:
        """Sky colours (N, 3) of pixels (rows, cols) above the horizon, from ``_sky_dome``."""
        step = 720.0 / self.width
        bearing = np.mod(heading + (self.column_offset[cols]), 360.0)
        j = np.minimum((bearing / step).astype(np.intp), sky.shape[1] - 1)
        flat = np.minimum(rows // 2, sky.shape[0] - 1) * sky.shape[1] + j
        return np.take(sky.reshape(-1, 3), flat, axis=0)

    def _ground_points(self, cam: Camera, dirs: np.ndarray, pixels: np.ndarray, d: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground points (x, y) (G,) float32 and materials (G,) uint8 seen by G column-major pixels
        at horizontal distances ``d``; beyond ``ground_range_m`` the ground is BACKGROUND."""
        col = self.cols[pixels]
        gx = np.float32(cam.x) + d * dirs[col, 0].astype(np.float32)
        gy = np.float32(cam.y) + d * dirs[col, 1].astype(np.float32)
        material = np.full(pixels.shape[0], BACKGROUND, np.uint8)
        near = np.flatnonzero(d <= self.cfg.ground_range_m)
        material[near] = self.scene.ground.lookup(gx[near], gy[near])
        return gx, gy, material

    def pixel_classes(self, i: int) -> dict[str, np.ndarray]:
        """What kind of thing each pixel of location i's panorama shows, for checks and figures.

        ``kind`` (H, W) int16: -1 sky, -2 ground, else the solid kind (``geoloc.views.solids``);
        ``material`` (H, W) uint8 ground material (255 off the ground); ``feature`` (H, W) int64 the
        World feature a solid comes from (-1 for none).
        """
        rngs = self.streams(i)
        cam = self.camera(i, rngs[POSE])
        view = self.trace_view(cam, rngs[PEOPLE])
        hit, depth = view.trace.hit_cm, view.trace.depth_cm
        kind = np.where(np.isfinite(depth), -2, -1).astype(np.int16)
        feature = np.full(hit.shape, -1, np.int64)
        seen = hit >= 0
        kind[seen] = view.kind[hit[seen]]
        solid = view.trace.hits.solid[hit[seen]]
        static = solid < self.scene.num_static
        feature[np.flatnonzero(seen)[static]] = self.scene.feature[solid[static]]
        material = np.full(hit.shape, 255, np.uint8)
        gp = np.flatnonzero((hit < 0) & np.isfinite(depth))
        material[gp] = self._ground_points(cam, view.directions, gp, depth[gp])[2]
        W, H = self.width, self.height
        return {name: a.reshape(W, H).T.copy() for name, a in
                (("kind", kind), ("material", material), ("feature", feature))}

    def _camera_effects(self, out: np.ndarray, cond: Conditions, sensor: np.random.Generator) -> np.ndarray:
        """Lens blur (wrapping around the 360-degree seam) and sensor noise of an exposed (H, W, 3) uint8."""
        c, H, W = self.cfg, self.height, self.width
        u = sensor.random(3)
        sigma = cond.blur_deg / 360.0 * W
        if sigma > 0.05:
            out = lens_blur(out, sigma)
        if c.appearance.sensor_noise > 0:
            oy, ox = int(u[0] * H), int(u[1] * W)
            noisy = out.astype(np.int16) + self.noise_bank[oy:oy + H, ox:ox + W]
            out = np.clip(noisy, 0, 255).astype(np.uint8)
        return np.ascontiguousarray(out)


def _quantise(colour: np.ndarray, gain: np.float32) -> np.ndarray:
    """Linear colours (N, 3) in [0, 1] times the exposure ``gain`` -> (N,) uint32 packed RGBA (alpha 0),
    so that pixels are scattered as one 4-byte word each."""
    colour *= gain
    np.clip(colour, 0.0, 255.0, out=colour)
    packed = np.zeros((colour.shape[0], 4), np.uint8)
    packed[:, :3] = colour
    return packed.view(np.uint32).reshape(-1)


def lens_blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur of an (H, W, 3) uint8 panorama, wrapping around its 360-degree seam.

    Small sigmas (<= 1.5 px) use one box filter of the same variance, larger ones Pillow's
    GaussianBlur (three boxes).
    """
    pad = int(np.ceil(3 * sigma)) + 2
    wide = Image.fromarray(np.concatenate([image[:, -pad:], image, image[:, :pad]], axis=1))
    if sigma <= 1.5:
        # One box of the same variance (width 2r + 1, variance ((2r + 1)^2 - 1) / 12): 3x faster.
        blurred = wide.filter(ImageFilter.BoxBlur(float(np.sqrt(12.0 * sigma * sigma + 1.0) - 1.0) / 2.0))
    else:
        blurred = wide.filter(ImageFilter.GaussianBlur(radius=sigma))
    return np.asarray(blurred)[:, pad:-pad]
