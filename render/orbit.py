"""The 3D window's orbit camera (`fpm view` on a `dimension: 3` scene): azimuth, elevation and
distance about a target point, z up, the conventions of render/camera3d.py (azimuth from +x
towards +y, elevation above the x–y plane). Pure numpy: the same perspective GGUI's
`ti.ui.Camera` draws with (a look-at view and a vertical field of view `fov`), so a point's
pixel here is where the window draws it; picking and tests use `project`.

The window's scene fills the whole window but the panel covers its right part: the eye is
shifted sideways so that the target appears at the centre of the canvas left of the panel.
"""
from __future__ import annotations

import math

import numpy as np

ORBIT_DEG_PER_PX = 0.4      # mouse drag: degrees of azimuth / elevation per pixel
ELEVATION_MAX = 85.0        # [deg] the view never looks straight down (up vector stays defined)


class OrbitCamera:
    def __init__(self, width, height, canvas_width, azimuth=30.0, elevation=20.0, fov=45.0):
        self.W, self.H, self.cw = float(width), float(height), float(canvas_width)
        self.azimuth, self.elevation, self.fov = float(azimuth), float(elevation), float(fov)
        self.target = np.zeros(3)
        self.distance = 10.0

    # -- the view ---------------------------------------------------------------------------
    def basis(self):
        """(right, up, back) unit vectors; `back` points from the target towards the eye."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        back = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        right = np.array([-math.sin(az), math.cos(az), 0.0])
        return right, np.cross(back, right), back

    def half_height(self):
        """Half the world height [m] seen at the target's distance."""
        return self.distance * math.tan(math.radians(self.fov / 2))

    def eye_and_centre(self):
        right, _, back = self.basis()
        # the target at the canvas centre (x = cw / 2): the view centre is beside it
        shift = (1.0 - self.cw / self.W) * self.half_height() * self.W / self.H
        centre = self.target + shift * right
        return centre + self.distance * back, centre

    def apply(self, ti_camera):
        eye, centre = self.eye_and_centre()
        ti_camera.position(*map(float, eye))
        ti_camera.lookat(*map(float, centre))
        ti_camera.up(0.0, 0.0, 1.0)
        ti_camera.fov(self.fov)

    def project(self, X):
        """(N, 2) window pixels (y down) and (N,) depth in front of the eye [m] of points X (N, 3)."""
        X = np.asarray(X, float).reshape(-1, 3)
        right, up, back = self.basis()
        eye, _ = self.eye_and_centre()
        rel = X - eye
        z = -(rel @ back)
        t = math.tan(math.radians(self.fov / 2))
        zs = np.where(z > 1e-9, z, 1e-9)
        nx = (rel @ right) / (zs * t * self.W / self.H)
        ny = (rel @ up) / (zs * t)
        return np.stack([(nx + 1) / 2 * self.W, (1 - ny) / 2 * self.H], axis=1), z

    # -- moves --------------------------------------------------------------------------------
    def fit(self, points, margin=1.05, band_px=0.0):
        """Target at the bounding-box centre, distance so that the bounding sphere fits the canvas
        less a band of `band_px` at its top and bottom (the title and messages)."""
        P = np.asarray(points, float).reshape(-1, 3)
        lo, hi = P.min(axis=0), P.max(axis=0)
        self.target = (lo + hi) / 2
        R = max(float(np.linalg.norm(P - self.target, axis=1).max()), 0.5)
        t = math.tan(math.radians(self.fov / 2))
        half = min(math.atan(t * (self.H - 2 * band_px) / self.H), math.atan(t * self.cw / self.H))
        self.distance = margin * R / math.sin(half)
        self.fit_distance = self.distance

    def orbit(self, dx_px, dy_px):
        self.azimuth = (self.azimuth - ORBIT_DEG_PER_PX * dx_px) % 360.0
        self.elevation = float(np.clip(self.elevation + ORBIT_DEG_PER_PX * dy_px, -ELEVATION_MAX, ELEVATION_MAX))

    def pan(self, dx_px, dy_px):
        """Drag the picture by (dx, dy) pixels: the target moves the other way in the view plane."""
        right, up, _ = self.basis()
        m_per_px = 2 * self.half_height() / self.H
        self.target = self.target - m_per_px * (dx_px * right - dy_px * up)

    def zoom(self, factor):
        """factor < 1 comes closer."""
        self.distance = float(np.clip(self.distance * factor, 1e-3, 1e6))

    def view_plane_point(self, px, py, through):
        """The world point under pixel (px, py) in the plane through `through` facing the eye."""
        right, up, back = self.basis()
        eye, _ = self.eye_and_centre()
        t = math.tan(math.radians(self.fov / 2))
        nx, ny = 2 * px / self.W - 1, 1 - 2 * py / self.H
        ray = -back + nx * t * self.W / self.H * right + ny * t * up
        depth = float((np.asarray(through, float) - eye) @ -back)
        return eye + depth * ray

    def state(self):
        return {"azimuth": round(self.azimuth, 3), "elevation": round(self.elevation, 3),
                "distance": round(self.distance, 4), "target": [round(float(v), 4) for v in self.target]}
