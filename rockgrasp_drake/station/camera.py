"""The SR4000's artefacts, simulated: a LeafSystem between the ``RgbdSensor``'s
``depth_image_32f`` output and whatever consumes depth.

:class:`ToFNoise` adds mixed pixels at depth edges, amplitude dropouts, Gaussian range noise and a
per-frame range bias (``docs/robot_facts.md`` §3.2–3.3). Its parameters are
:class:`~rockgrasp_drake.description.camera.ToFNoiseConfig`; the invalid-depth convention it keeps
is :mod:`rockgrasp_drake.robot.perception.depth`'s: 0 and +inf pixels stay as rendered, NaN stays
NaN, a dropped pixel becomes **NaN**, and a noisy value that leaves the depth range becomes the
matching sentinel (0 below ``z_near``, +inf above ``z_far``).

-----------
The relative amplitude of a pixel (1 for a white Lambertian surface facing the camera at d0) is

    A = ρ cos θ / (r / d0)²

with r the range along the pixel's ray (a ToF camera measures range, not z), θ the incidence angle
between the ray and the surface normal, and ρ the scene reflectivity. The range noise is

    σ_r(r, θ) = σ0 · A^(−p/2) = σ0 · (r / d0)^p / (ρ cos θ)^(p/2)

with p = ``depth_exponent``. Phase-shift ToF has σ ∝ √B / A (docs/robot_facts.md §3.3), so p = 2 is
the ambient/dark-dominated regime (σ ∝ d² / (ρ cos θ), the §3.3 suggested model, the default) and p
= 1 the signal-shot-noise regime (σ ∝ d / √(ρ cos θ)): one exponent moves between the two regimes
while σ stays a function of the amplitude alone, which is what the physics says. cos θ is floored at
0.05 (87°) so σ stays finite at silhouettes. The noise (and the per-frame bias) moves a point along
its ray: z' = z + n · z / r. A pixel drops out (NaN) when A < ``min_amplitude``.

Mixed pixels: a valid pixel whose most different valid 4-neighbour differs by more than
``edge_threshold_m`` becomes, with probability ``mixed_pixel_probability``, w·z + (1 − w)·z_nb with
w ~ U(0, 1) (both sides of an edge can mix). Edges against "nothing" (0/inf/NaN) are not mixed.
The incidence angle comes from the rendered (pre-noise) depth: each pixel is back-projected and
the normal is the cross product of horizontal and vertical neighbour differences, taking on each
axis the one-sided difference with the smaller depth change so that edges do not tilt normals.

Every random draw for a frame comes from ``np.random.default_rng([seed, frame_index])`` with
``frame_index = round(t · 1e6)`` (t = context time): the same seed and time give the same image, and
there is no hidden Python state. The draws are made in a fixed order whatever effects are switched
on, so turning one effect off does not change the others.
"""

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from rockgrasp_drake.core.errors import InputError
from rockgrasp_drake.description.camera import (
    DEPTH_TOO_CLOSE,
    DEPTH_TOO_FAR,
    SR4000_Z_FAR_M,
    SR4000_Z_NEAR_M,
    ToFNoiseConfig,
)
from rockgrasp_drake.robot.perception.depth import (
    _check_depth,
    _incidence_cosine,
    _ray_components,
    valid_depth_mask,
)

#: Floor on cos θ in the noise formula (θ ≤ 87°), so σ stays finite at silhouettes.
_MIN_COS_INCIDENCE = 0.05


def tof_range_sigma_m(config: ToFNoiseConfig, range_m, cos_incidence) -> np.ndarray:
    """σ_r = σ0 (r/d0)^p / (ρ cos θ)^(p/2) (range noise, 1σ), with cos θ floored at 0.05."""
    r, c = _as_float(range_m), _as_float(cos_incidence)
    c = np.maximum(c, _MIN_COS_INCIDENCE)
    p = config.depth_exponent
    return config.sigma0_m * (r / config.d0_m) ** p / (config.reflectivity * c) ** (p / 2)


def tof_relative_amplitude(config: ToFNoiseConfig, range_m, cos_incidence) -> np.ndarray:
    """A = ρ cos θ / (r/d0)²: 1 for a white frontal target at d0."""
    r, c = _as_float(range_m), _as_float(cos_incidence)
    c = np.clip(c, 0.0, 1.0)
    return config.reflectivity * c / (r / config.d0_m) ** 2


def _as_float(x) -> np.ndarray:
    """x as a float array, keeping float32 (the pipeline's type) and promoting anything else."""
    a = np.asarray(x)
    return a if a.dtype in (np.float32, np.float64) else a.astype(np.float64)


class ToFNoise(LeafSystem):
    """Adds SR4000 artefacts to a rendered depth image (see the module doc for the model).

    Ports: input ``depth_image`` (``ImageDepth32F``), output ``depth_image`` (``ImageDepth32F``,
    same size). The output depends on the context time (the frame index) and the input only.
    """

    def __init__(
        self,
        config: ToFNoiseConfig,
        camera_info: CameraInfo,
        depth_range: tuple[float, float] = (SR4000_Z_NEAR_M, SR4000_Z_FAR_M),
    ) -> None:
        super().__init__()
        if not isinstance(config, ToFNoiseConfig):
            raise InputError("config", f"a ToFNoiseConfig, got {type(config).__name__}")
        config.validate()
        z_near, z_far = (float(x) for x in depth_range)
        if not (0 < z_near < z_far):
            raise InputError(
                "depth_range", f"(z_near, z_far) with 0 < z_near < z_far, got {depth_range}"
            )
        self._config = config
        self._info = camera_info
        self._z_near, self._z_far = z_near, z_far
        rx, ry = _ray_components(camera_info)
        # float32 throughout: half the memory traffic, and the input is float32 anyway.
        self._rx = rx[None, :].astype(np.float32)
        self._ry = ry[:, None].astype(np.float32)
        # z / r = 1 / |ray|: converts a range offset into a depth offset.
        self._cos_ray = (1.0 / np.sqrt(self._rx**2 + self._ry**2 + 1.0)).astype(np.float32)
        width, height = camera_info.width(), camera_info.height()
        self._input = self.DeclareAbstractInputPort(
            "depth_image", Value[ImageDepth32F](ImageDepth32F(width, height))
        )
        self.DeclareAbstractOutputPort(
            "depth_image",
            lambda: Value[ImageDepth32F](ImageDepth32F(width, height)),
            self._calc_output,
            prerequisites_of_calc={self.time_ticket(), self._input.ticket()},
        )

    @property
    def config(self) -> ToFNoiseConfig:
        return self._config

    def frame_index(self, time_s: float) -> int:
        """The generator key for a frame taken at ``time_s``: round(t · 1e6) (µs)."""
        return round(time_s * 1e6)

    def _calc_output(self, context, output) -> None:
        image = self._input.Eval(context)
        depth = _check_depth(image.data, self._info, "ToFNoise input depth_image")
        noisy = self.apply(depth, context.get_time())
        output.get_mutable_value().mutable_data[:, :, 0] = noisy

    def apply(self, depth: np.ndarray, time_s: float) -> np.ndarray:
        """The noisy (H, W) float32 image for ``depth`` (true depth) observed at ``time_s``."""
        cfg = self._config
        z_in = _check_depth(depth, self._info)
        if not cfg.enabled:
            return z_in.astype(np.float32, copy=True)
        frame = self.frame_index(time_s)
        if frame < 0:
            raise InputError("time", f"a non-negative context time, got {time_s}")
        rng = np.random.default_rng([cfg.seed, frame])
        # Fixed draw order, whatever is switched on.
        f32 = np.float32
        shape = z_in.shape
        bias = f32(rng.standard_normal())
        u_mix = rng.random(shape, dtype=f32)
        w_mix = rng.random(shape, dtype=f32)
        gauss = rng.standard_normal(shape, dtype=f32)

        z_true = z_in.astype(f32, copy=False)
        valid = valid_depth_mask(z_true)
        z = np.where(valid, z_true, f32(0))

        # (1) Mixed pixels: blend with the most different valid 4-neighbour across an edge.
        if cfg.mixed_pixels and cfg.mixed_pixel_probability > 0:
            jump = _largest_neighbour_jump(z, valid)  # other − z
            mix = (np.abs(jump) > cfg.edge_threshold_m) & (u_mix < cfg.mixed_pixel_probability)
            # w z + (1 − w) other
            z = np.where(mix, z + (f32(1) - w_mix) * jump, z)

        noisy_gauss = cfg.gaussian and cfg.sigma0_m > 0
        if cfg.dropouts or noisy_gauss:
            cos = _incidence_cosine(z_true, self._rx, self._ry)
            r = np.where(valid, z / self._cos_ray, f32(1))  # range along the ray
        out_valid = valid
        # (2) Dropouts where the returned amplitude is too low.
        if cfg.dropouts:
            dropped = valid & (tof_relative_amplitude(cfg, r, cos) < cfg.min_amplitude)
            out_valid = valid & ~dropped
        # (3) Gaussian range noise, along each ray; (4) the per-frame range bias.
        dr = bias * f32(cfg.bias_std_m)
        if noisy_gauss:
            dr = dr + gauss * tof_range_sigma_m(cfg, r, cos).astype(f32, copy=False)
        z = z + dr * self._cos_ray

        # Invalid pixels keep their sentinel / NaN; values pushed out of range get a sentinel.
        out = np.where(out_valid, z, z_true)
        if cfg.dropouts:
            out[dropped] = np.nan
        out[out_valid & (z < self._z_near)] = DEPTH_TOO_CLOSE
        out[out_valid & (z > self._z_far)] = DEPTH_TOO_FAR
        return out.astype(np.float32, copy=False)


def _largest_neighbour_jump(z: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per pixel, (neighbour − z) for the valid 4-neighbour farthest in depth (0 if none)."""
    best = np.zeros_like(z)
    for axis in (1, 0):
        zt, vt, bt = (z, valid, best) if axis == 1 else (z.T, valid.T, best.T)
        d = zt[:, 1:] - zt[:, :-1]  # right/down neighbour minus pixel
        d[~(vt[:, 1:] & vt[:, :-1])] = 0
        for view, cand in ((bt[:, :-1], d), (bt[:, 1:], -d)):
            np.copyto(view, cand, where=np.abs(cand) > np.abs(view))
    return best
