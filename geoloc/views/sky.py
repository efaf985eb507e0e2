"""Light and sky: the time of day, the weather, and the sky they paint.

Each panorama draws its own conditions from its random stream: a day of the year and a local
solar hour (``appearance.days``, ``appearance.hours``) give the sun's azimuth and elevation at the
World's latitude (the usual declination / hour-angle formulas); the weather (``clear``, ``hazy``,
``overcast`` with the configured weights) sets the cloud cover, the visibility (fog distance),
and the balance of direct sun and diffuse sky light. The sky is a zenith-to-horizon gradient that
warms as the sun sets, a glow around the sun, and a cloud layer at ``CLOUD_HEIGHT_M`` textured by
fractal noise at the point where each pixel's ray meets it. Written by hand: no solar-position or
sky-model library is in the environment, and degree-level accuracy is all a sky needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geoloc.views.config import AppearanceConfig
from geoloc.views.textures import sample

CLOUD_HEIGHT_M = 1500.0
CLOUD_TEXEL_M = 12.0
WEATHERS = ("clear", "hazy", "overcast")
# Per weather: zenith colour, horizon colour, cloud cover range, visibility (m), direct, ambient light.
_WEATHER = {
    "clear": ((0.30, 0.49, 0.80), (0.74, 0.81, 0.90), (0.0, 0.35), (2500.0, 5000.0), 0.85, 0.48),
    "hazy": ((0.44, 0.57, 0.74), (0.79, 0.81, 0.84), (0.2, 0.6), (700.0, 1500.0), 0.55, 0.62),
    "overcast": ((0.56, 0.59, 0.63), (0.76, 0.77, 0.79), (0.85, 1.0), (900.0, 2000.0), 0.12, 0.82),
}
_SUNSET = np.array([1.0, 0.62, 0.38])


@dataclass(frozen=True)
class Conditions:
    """The light of one panorama.

    ``sun_azimuth`` (degrees clockwise from north) and ``sun_elevation`` (degrees); ``weather`` one of
    WEATHERS; ``cloud_cover`` in [0, 1]; ``visibility_m`` fog distance; ``zenith``, ``horizon``,
    ``haze``, ``sun_colour`` (3,) RGB in [0, 1]; ``direct``, ``ambient`` light strengths;
    ``exposure`` multiplier; ``cloud_offset`` (2,) metres (wind); ``blur_deg`` camera blur sigma;
    ``warm_windows`` the share of windows lit (dusk).
    """

    sun_azimuth: float
    sun_elevation: float
    weather: str
    cloud_cover: float
    visibility_m: float
    zenith: np.ndarray
    horizon: np.ndarray
    haze: np.ndarray
    sun_colour: np.ndarray
    direct: float
    ambient: float
    exposure: float
    cloud_offset: np.ndarray
    blur_deg: float
    warm_windows: float

    def sun_vector(self) -> np.ndarray:
        """Unit vector towards the sun (east, north, up). (3,)"""
        az, el = np.deg2rad(self.sun_azimuth), np.deg2rad(self.sun_elevation)
        return np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])


def solar_position(latitude_deg: float, day_of_year: float, solar_hour: float) -> tuple[float, float]:
    """Sun (azimuth clockwise from north, elevation) in degrees for a latitude, day and solar hour."""
    phi = np.deg2rad(latitude_deg)
    decl = np.deg2rad(-23.44 * np.cos(2.0 * np.pi * (day_of_year + 10.0) / 365.0))
    hour_angle = np.deg2rad(15.0 * (solar_hour - 12.0))
    sin_el = np.sin(phi) * np.sin(decl) + np.cos(phi) * np.cos(decl) * np.cos(hour_angle)
    el = np.arcsin(np.clip(sin_el, -1.0, 1.0))
    cos_az = (np.sin(decl) - np.sin(el) * np.sin(phi)) / max(np.cos(el) * np.cos(phi), 1e-9)
    az = np.rad2deg(np.arccos(np.clip(cos_az, -1.0, 1.0)))
    if hour_angle > 0:
        az = 360.0 - az
    return float(az), float(np.rad2deg(el))


def draw_conditions(rng: np.random.Generator, cfg: AppearanceConfig, latitude_deg: float) -> Conditions:
    """The conditions of one panorama from its appearance random stream (a fixed number of draws)."""
    u = rng.random(12)
    names = [w for w in WEATHERS if cfg.weather.get(w, 0.0) > 0]
    weights = np.array([cfg.weather[w] for w in names], np.float64)
    pick = int(np.searchsorted(np.cumsum(weights) / weights.sum(), u[0], side="right"))
    weather = names[min(pick, len(names) - 1)]
    zenith, horizon, cover, vis, direct, ambient = _WEATHER[weather]
    day = cfg.days[0] + (cfg.days[1] - cfg.days[0]) * u[1]
    hour = cfg.hours[0] + (cfg.hours[1] - cfg.hours[0]) * u[2]
    az, el = solar_position(latitude_deg, day, hour)
    low = float(np.clip(1.0 - el / 18.0, 0.0, 1.0))
    dim = float(np.clip(el / 8.0, 0.15, 1.0))  # less light as the sun sets
    horizon = np.asarray(horizon) * (1 - 0.6 * low) + _SUNSET * 0.6 * low * (1.0 if weather != "overcast" else 0.3)
    zenith = np.asarray(zenith) * (1.0 - 0.35 * low)
    sun_colour = np.array([1.0, 0.96, 0.90]) * (1 - low) + np.array([1.0, 0.70, 0.45]) * low
    cloud_cover = cover[0] + (cover[1] - cover[0]) * u[3]
    visibility = vis[0] + (vis[1] - vis[0]) * u[4]
    direct_now = direct * dim * max(np.sin(np.deg2rad(max(el, 0.0))) ** 0.3, 0.0)
    ambient_now = ambient * (0.5 + 0.5 * dim)
    # Auto exposure: a level horizontal surface comes out about as bright whatever the light, jittered.
    level = ambient_now + 0.8 * direct_now * max(np.sin(np.deg2rad(el)), 0.0)
    exposure = float(np.exp2(cfg.exposure_stops * (2.0 * u[5] - 1.0) * 1.7) * np.clip(1.05 / level, 0.8, 1.8))
    blur = cfg.blur_deg[0] + (cfg.blur_deg[1] - cfg.blur_deg[0]) * u[6]
    return Conditions(
        sun_azimuth=az, sun_elevation=el, weather=weather, cloud_cover=float(cloud_cover),
        visibility_m=float(visibility), zenith=zenith * dim ** 0.5, horizon=horizon * dim ** 0.3,
        haze=horizon * dim ** 0.3 * 0.95, sun_colour=sun_colour,
        direct=direct_now, ambient=ambient_now, exposure=exposure,
        cloud_offset=np.array([u[7], u[8]]) * 20000.0, blur_deg=float(blur),
        warm_windows=0.25 * low * (1.0 if el < 6 else 0.3),
    )


def sky_colour(
    elevation: np.ndarray, bearing: np.ndarray, cond: Conditions, camera_xy: np.ndarray, clouds: np.ndarray
) -> np.ndarray:
    """Colour of the sky in directions (elevation, bearing) in radians. (N,), (N,) -> (N, 3) float32.

    ``clouds`` is a periodic fractal-noise tile (``textures.fractal_noise``).
    """
    el = np.maximum(np.asarray(elevation, np.float32), 0.0)
    bearing = np.asarray(bearing, np.float32)
    s = np.sin(el)
    cos_el = np.cos(el)
    t = (1.0 - s) ** 3
    zenith, horizon = cond.zenith.astype(np.float32), cond.horizon.astype(np.float32)
    out = zenith[None, :] + (horizon - zenith)[None, :] * t[:, None]
    east, north = np.sin(bearing), np.cos(bearing)
    sun = cond.sun_vector().astype(np.float32)
    cos_sun = (east * sun[0] + north * sun[1]) * cos_el + s * sun[2]
    glow = np.exp((cos_sun - 1.0) * 12.0) * np.float32(0.35 if cond.weather == "clear" else 0.2)
    out += glow[:, None] * cond.sun_colour.astype(np.float32)[None, :]
    if cond.weather != "overcast":
        disc = cos_sun > np.cos(np.deg2rad(0.8))
        out[disc] = np.maximum(out[disc], 1.4)
    # Clouds: where the ray meets the cloud layer (farther towards the horizon).
    reach = np.float32(CLOUD_HEIGHT_M) / np.maximum(s / np.maximum(cos_el, 1e-6), 0.03)
    cx = np.float32(camera_xy[0] + cond.cloud_offset[0]) + east * reach
    cy = np.float32(camera_xy[1] + cond.cloud_offset[1]) + north * reach
    v = sample(clouds, cx, cy, CLOUD_TEXEL_M)
    edge = np.float32(1.0 - cond.cloud_cover)
    if cond.cloud_cover < 0.99:
        density = np.clip((v - edge + 0.12) / 0.3, 0.0, 1.0)
    else:
        density = np.clip(0.6 + v * 0.4, 0.0, 1.0)
    shade = 0.55 + 0.45 * np.clip((v - edge) * 2.0 + 0.4, 0.0, 1.0)
    lit = np.float32(cond.ambient * 0.9) + np.float32(cond.direct * 0.35) * (1.0 + glow * 2.0)
    grey = 1.0 - shade if cond.weather == "overcast" else 1.0 - 0.6 * shade
    tint = ((horizon * 0.25 + 0.75) * (0.85 + 0.15 * cond.sun_colour.astype(np.float32)))[None, :]
    fade = np.clip(s * 6.0, 0.25, 1.0)  # distant clouds thin into the horizon haze
    a = (density * fade)[:, None]
    cloud = tint * (lit * (1.0 - 0.45 * grey))[:, None]
    return out + (cloud - out) * a
