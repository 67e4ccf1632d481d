# SPDX-License-Identifier: MIT
"""numpy reference of adapt3r's real-sensor input helper (include/adapt3r/camera/sensor_frame.hpp).

Transcribed from the helper's specification (the task statement and the semantics documented at
the top of the C++ header), not from its C++ code: one camera's native colour and depth frames
in, that camera's model input out (u8 RGB [H, W, 3], float32 metres [H, W], K at that size).
Every function takes `dt` (np.float32 or np.float64), the Scalar of the C++ template, and
evaluates in that type, one IEEE operation at a time in the order written (numpy applies no FMA),
so the C++ float and double results can be compared value by value.

  window(Hc, Wc, H, W, fit)          the colour window (x0, y0, cw, ch) the output covers
  resize_color(rgb, win, H, W, mode, dt) -> (u8 [H, W, 3], pre-rounding values [H, W, 3])
  scale_intrinsics(K, win, H, W, dt) -> (fx, fy, cx, cy)
  decode_depth(raw, units, dt)       u16 raw / units, or sanitised float metres
  register_depth(depth_m, ...)       depth registered to the native colour image (0 = no reading)
  resize_depth(native, win, H, W)    centred nearest pick, float32 output
  prepare(config, rgb, raw_depth, dt) the whole helper
"""
import numpy as np

STRETCH, CENTER_CROP = "stretch", "center_crop"
AREA, BILINEAR = "area", "bilinear"
# rs2_distortion codes (librealsense): none, inverse Brown-Conrady, Brown-Conrady.
LENS_NONE, LENS_INVERSE_BC, LENS_BC = 0, 2, 4


def window(Hc, Wc, H, W, fit):
    """(x0, y0, cw, ch): the whole frame for stretch; for center_crop the largest centred window
    of the output's aspect ratio, its size rounded down to whole pixels and its offset
    floor((frame - window) / 2)."""
    if fit == STRETCH:
        return 0, 0, Wc, Hc
    if Wc * H >= Hc * W:  # the frame is at least as wide as the output: crop columns
        cw, ch = (Hc * W) // H, Hc
    else:
        cw, ch = Wc, (Wc * H) // W
    if cw <= 0 or ch <= 0:
        raise ValueError("empty centre-crop window")
    return (Wc - cw) // 2, (Hc - ch) // 2, cw, ch


def _area_axis(n_in, n_out):
    """Output i averages source [floor(i*in/out), ceil((i+1)*in/out)): adaptive_avg_pool's windows."""
    i = np.arange(n_out)
    return (i * n_in) // n_out, ((i + 1) * n_in + n_out - 1) // n_out


def _bilinear_axis(n_in, n_out, dt):
    """torch's align_corners=False taps: src = max(in/out * (i + 0.5) - 0.5, 0) in dt."""
    scale = dt(n_in) / dt(n_out)
    src = scale * (np.arange(n_out).astype(dt) + dt(0.5)) - dt(0.5)
    src = np.maximum(src, dt(0))
    i0 = np.floor(src).astype(np.int64)
    i1 = np.minimum(i0 + 1, n_in - 1)
    l1 = src - i0.astype(dt)
    l0 = dt(1) - l1
    return i0, i1, l0, l1


def resize_color(rgb, win, H, W, mode, dt):
    """The window of u8 `rgb` [Hc, Wc, 3] resized to [H, W, 3]: area = torch
    F.interpolate(mode="area") (window sum, then / rows, then / columns), bilinear = torch
    F.interpolate(mode="bilinear", align_corners=False, antialias=False) as
    (a*wx0 + b*wx1)*wy0 + (c*wx0 + d*wx1)*wy1. Rounded half to even, clamped to [0, 255]."""
    x0, y0, cw, ch = win
    src = rgb[y0:y0 + ch, x0:x0 + cw].astype(np.int64)
    if mode == AREA:
        ys, ye = _area_axis(ch, H)
        xs, xe = _area_axis(cw, W)
        # integer window sums (exact), via a summed-area table
        sat = np.zeros((ch + 1, cw + 1, 3), np.int64)
        sat[1:, 1:] = src.cumsum(0).cumsum(1)
        s = (sat[ye][:, xe] - sat[ys][:, xe] - sat[ye][:, xs] + sat[ys][:, xs])
        kh = (ye - ys).astype(dt)[:, None, None]
        kw = (xe - xs).astype(dt)[None, :, None]
        v = (s.astype(dt) / kh) / kw
    elif mode == BILINEAR:
        yi0, yi1, ly0, ly1 = _bilinear_axis(ch, H, dt)
        xi0, xi1, lx0, lx1 = _bilinear_axis(cw, W, dt)
        f = src.astype(dt)
        lx0, lx1 = lx0[None, :, None], lx1[None, :, None]
        t0 = f[yi0][:, xi0] * lx0 + f[yi0][:, xi1] * lx1
        t1 = f[yi1][:, xi0] * lx0 + f[yi1][:, xi1] * lx1
        v = t0 * ly0[:, None, None] + t1 * ly1[:, None, None]
    else:
        raise ValueError(mode)
    return np.clip(np.rint(v), 0, 255).astype(np.uint8), v


def scale_intrinsics(K, win, H, W, dt):
    """(fx', fy', cx', cy') at the output size: s = out / window per axis, fx' = fx * s,
    cx' = ((cx - x0) + 0.5) * s - 0.5 (pixel centres at integer indices); an axis the resize
    does not scale keeps cx - x0 exactly."""
    x0, y0, cw, ch = win
    K = K.astype(dt)

    def axis(f, c, off, n_in, n_out):
        c = c - dt(off)
        if n_in == n_out:
            return f, c
        s = dt(n_out) / dt(n_in)
        return f * s, (c + dt(0.5)) * s - dt(0.5)

    fx, cx = axis(K[0, 0], K[0, 2], x0, cw, W)
    fy, cy = axis(K[1, 1], K[1, 2], y0, ch, H)
    return fx, fy, cx, cy


def decode_depth(raw, units, dt):
    """Metres in dt: u16 raw / units (0 stays 0); float raw as is, NaN, inf and values <= 0 -> 0."""
    if raw.dtype == np.uint16:
        return raw.astype(dt) / dt(units)
    d = raw.astype(dt)
    return np.where(np.isfinite(d) & (d > 0), d, dt(0)).astype(dt)


# ---- camera model: librealsense's Brown-Conrady / inverse Brown-Conrady layout (k1 k2 p1 p2 k3)

def _radial(c, r2, dt):
    return dt(1) + ((c[4] * r2 + c[1]) * r2 + c[0]) * r2


def _tangential(c, bx, by, tx, ty, r2, dt):
    two = dt(2)
    return (bx + two * c[2] * tx * ty + c[3] * (r2 + two * tx * tx),
            by + two * c[3] * tx * ty + c[2] * (r2 + two * ty * ty))


def distort(model, c, x, y, dt):
    """Ideal normalised (x, y) -> distorted, as rs2_project_point_to_pixel applies the lens."""
    if model == LENS_NONE:
        return x, y
    r2 = x * x + y * y
    f = _radial(c, r2, dt)
    if model == LENS_BC:
        return _tangential(c, x * f, y * f, x, y, r2, dt)
    if model == LENS_INVERSE_BC:
        xf, yf = x * f, y * f
        return _tangential(c, xf, yf, xf, yf, r2, dt)
    raise ValueError(model)


def undistort(model, c, dx, dy, dt, iterations=10):
    """Inverse of distort by rs2_deproject_pixel_to_point's fixed-point iteration."""
    if model == LENS_NONE:
        return dx, dy
    x, y = dx, dy
    for _ in range(iterations):
        r2 = x * x + y * y
        inv_f = dt(1) / _radial(c, r2, dt)
        tx, ty = (x, y) if model == LENS_BC else (x / inv_f, y / inv_f)
        sx, sy = _tangential(c, dt(0), dt(0), tx, ty, r2, dt)
        x = (dx - sx) * inv_f
        y = (dy - sy) * inv_f
    return x, y


def normalised_rays(K, model, c, u, v, dt):
    """The point at depth 1 seen at continuous pixel (u, v): (x, y) with z = 1. With a lens,
    undistort((u - cx) / fx, (v - cy) / fy); without, ((u - cx) * 1) / fx."""
    fx, fy, cx, cy = dt(K[0, 0]), dt(K[1, 1]), dt(K[0, 2]), dt(K[1, 2])
    if model == LENS_NONE:
        return ((u - cx) * dt(1)) / fx, ((v - cy) * dt(1)) / fy
    return undistort(model, c, (u - cx) / fx, (v - cy) / fy, dt)


def transform(T, x, y, z, dt):
    """p_a = T_a_b p_b per row as ((x*R0 + y*R1) + z*R2) + t, no FMA."""
    T = T.astype(dt)
    return tuple(((x * T[i, 0] + y * T[i, 1]) + z * T[i, 2]) + T[i, 3] for i in range(3))


def project(K, model, c, x, y, z, dt):
    """Continuous colour pixel of camera-frame point (x, y, z), z > 0."""
    dx, dy = distort(model, c, x / z, y / z, dt)
    return dt(K[0, 0]) * dx + dt(K[0, 2]), dt(K[1, 1]) * dy + dt(K[1, 2])


def register_depth(depth_m, Kd, model_d, cd, Kc, model_c, cc, T_color_depth, Hc, Wc, dt):
    """Depth (metres, [Hd, Wd], 0 = no reading) registered to the native colour image [Hc, Wc].

    Each depth pixel (x, y) with d > 0: the points at depth d behind its corners (x - 0.5,
    y - 0.5) and (x + 0.5, y + 0.5) and its centre (x, y) (ray at depth 1 times d), mapped by
    T_color_depth; skipped unless all three have colour-frame z > 0 (the centre's finite) and finite
    projections. The
    corners' colour pixels are rounded with floor(p + 0.5) and every colour pixel of the rectangle
    between them (inclusive, clipped to the image) keeps the smallest centre z written to it."""
    Hd, Wd = depth_m.shape
    cd = [dt(v) for v in cd]
    cc = [dt(v) for v in cc]
    d = depth_m.astype(dt)
    ys, xs = np.mgrid[0:Hd, 0:Wd]
    xs, ys = xs.astype(dt), ys.astype(dt)
    half = dt(0.5)
    corners = []
    for off in (-half, half):
        nx, ny = normalised_rays(Kd, model_d, cd, xs + off, ys + off, dt)
        corners.append(transform(T_color_depth, nx * d, ny * d, d, dt))
    nx, ny = normalised_rays(Kd, model_d, cd, xs, ys, dt)
    centre = transform(T_color_depth, nx * d, ny * d, d, dt)
    z = centre[2]
    ok = (d > 0) & (z > 0) & np.isfinite(z) & (corners[0][2] > 0) & (corners[1][2] > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pix = [project(Kc, model_c, cc, *p, dt) for p in corners]
    rounded = [(np.floor(u + half), np.floor(v + half)) for u, v in pix]
    for u, v in rounded:
        ok &= np.isfinite(u) & np.isfinite(v)
    (ua, va), (ub, vb) = rounded
    ulo, uhi = np.minimum(ua, ub), np.maximum(ua, ub)
    vlo, vhi = np.minimum(va, vb), np.maximum(va, vb)
    ok &= (uhi >= 0) & (ulo <= Wc - 1) & (vhi >= 0) & (vlo <= Hc - 1)
    ulo, uhi = ulo[ok], uhi[ok]
    vlo, vhi = vlo[ok], vhi[ok]
    ulo = np.maximum(ulo, 0).astype(np.int64)
    uhi = np.minimum(uhi, Wc - 1).astype(np.int64)
    vlo = np.maximum(vlo, 0).astype(np.int64)
    vhi = np.minimum(vhi, Hc - 1).astype(np.int64)
    zk = z[ok]
    out = np.full(Hc * Wc, np.inf, dt)
    for dv in range(int((vhi - vlo).max(initial=-1)) + 1):
        for du in range(int((uhi - ulo).max(initial=-1)) + 1):
            m = (vlo + dv <= vhi) & (ulo + du <= uhi)
            np.minimum.at(out, (vlo[m] + dv) * Wc + ulo[m] + du, zk[m])
    out[np.isinf(out)] = 0
    return out.reshape(Hc, Wc)


def nearest_centred(n_in, n_out):
    """Source index of output i: floor((i + 0.5) * in / out) in exact integer arithmetic, clamped."""
    i = np.arange(n_out)
    return np.minimum(((2 * i + 1) * n_in) // (2 * n_out), n_in - 1)


def resize_depth(native, win, H, W):
    """The window of native colour-sized metres picked by the centred nearest rule, as float32."""
    x0, y0, cw, ch = win
    rows = y0 + nearest_centred(ch, H)
    cols = x0 + nearest_centred(cw, W)
    return native[rows][:, cols].astype(np.float32)


def prepare(cfg, rgb, raw_depth, dt):
    """The helper on one camera. cfg keys: Hc Wc Hd Wd H W aligned fit resize units K_color
    lens_color_model lens_color K_depth lens_depth_model lens_depth T_color_depth.
    Returns dict(rgb, rgb_value, depth_m, K (3x3 in dt), registered (native or None), window)."""
    win = window(cfg["Hc"], cfg["Wc"], cfg["H"], cfg["W"], cfg["fit"])
    rgb_out, rgb_value = resize_color(rgb, win, cfg["H"], cfg["W"], cfg["resize"], dt)
    fx, fy, cx, cy = scale_intrinsics(cfg["K_color"], win, cfg["H"], cfg["W"], dt)
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dt)
    d = decode_depth(raw_depth, cfg["units"], dt)
    registered = None
    if cfg["aligned"]:
        native = d
    else:
        registered = register_depth(d, cfg["K_depth"], cfg["lens_depth_model"], cfg["lens_depth"],
                                    cfg["K_color"], cfg["lens_color_model"], cfg["lens_color"],
                                    cfg["T_color_depth"], cfg["Hc"], cfg["Wc"], dt)
        native = registered
    depth = resize_depth(native, win, cfg["H"], cfg["W"])
    return dict(rgb=rgb_out, rgb_value=rgb_value, depth_m=depth, K=K, registered=registered,
                window=win)
