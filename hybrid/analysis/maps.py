"""Column-density maps of snapshots and a movie of them (``hybrid plot --what maps``,
``--movie``).

The map is the SPH estimate of the surface density, Sigma(x, y) = sum_j m_j int W(|r - r_j|,
h_j) dz, each particle's kernel integrated along the line of sight onto the pixels (the
column-integrated interpolation of SPLASH, Price 2007, PASA 24, 159). yt does the integral
(yt.utilities.lib.pixelization_routines.pixelize_sph_kernel_projection, the routine behind
its SPH projections; Turk et al. 2011, ApJS 192, 9), with the snapshot's kernel and its
support H = 2h (hybrid.io.snapshot.yt_load). It is called on the snapshot's arrays rather
than through ``yt.load(...).proj(...)`` for two reasons, both measured on the thesis scene
at N = 1e4 (2026-12-17): yt sets up its field system for every dataset it opens (3-5 s a
snapshot whatever N, most of the cost of a movie), and its projection keeps only the
particles whose centres lie inside the map's window, so the diffuse debris whose kernels
reach into the window from outside (h up to 150 Rsun at t = 100, 1900 Rsun at t = 1000) is
missing from the map.
Written by hand here is only the figure, the common colour scale across a run, the markers
of the BH and the other point masses, and the movie, which imageio-ffmpeg encodes with the
ffmpeg it ships.

Maps of one call share one logarithmic colour scale, from the largest pixel of all of them
down ``decades`` orders of magnitude, so that frames of a movie and the runs of a comparison
can be read against each other.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

__all__ = ["ColumnDensityMap", "column_density", "colour_range", "map_figure",
           "default_width", "frame_rgb", "write_maps", "AXES"]

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass
class ColumnDensityMap:
    """One projected map: ``sigma_g_per_cm2`` (ny, nx) with the extent [x0, x1, y0, y1] in
    Rsun of the plane's two axes, and the point masses' positions in that plane."""

    t: float
    sigma_g_per_cm2: np.ndarray
    extent: tuple
    axes: tuple                 # the names of the plane's (horizontal, vertical) axes
    bh: np.ndarray              # (n, 2) BH positions in the plane [Rsun]
    others: np.ndarray          # (n, 2) other point masses (a core, companions)
    label: str = ""


def _plane(axis: int) -> tuple[int, int]:
    # yt's image axes for a projection along `axis` (ds.coordinates.x_axis / y_axis)
    return {0: (1, 2), 1: (2, 0), 2: (0, 1)}[axis]


def column_density(path: str | Path, *, width: float, resolution: int = 400,
                   centre: str | tuple = "origin", axis: str = "z",
                   label: str = "") -> ColumnDensityMap:
    """The column density of the snapshot at ``path`` on a ``resolution``^2 grid of side
    ``width`` [Rsun] about ``centre``: "origin" (the run's frame, its centre of mass),
    "bh" (the first BH), "densest" (the densest gas particle, the remnant's core while there
    is one) or a point (x, y, z) in Rsun; projected along ``axis`` ("x", "y" or "z")."""
    from yt.utilities.lib.pixelization_routines import pixelize_sph_kernel_projection

    from hybrid.io.snapshot import YT_KERNELS, attr_str
    from hybrid.units import get_units

    if axis not in AXES:
        raise ValueError(f"axis: got {axis!r}; choose one of x, y, z")
    iax = AXES[axis]
    ih, iv = _plane(iax)
    with h5py.File(path, "r") as f:
        t = float(f["Header"].attrs["Time"])
        if "PartType0" not in f:
            raise ValueError(f"{path}: no gas to map")
        g = f["PartType0"]
        pos, h, m, rho = (g[k][()] for k in ("Coordinates", "SmoothingLength", "Masses",
                                              "Density"))
        bh = f["PartType5/Coordinates"][()] if "PartType5" in f else np.zeros((0, 3))
        others = f["PartType4/Coordinates"][()] if "PartType4" in f else np.zeros((0, 3))
        kernel = attr_str(f["Parameters"].attrs, "sph:kernel", "wendland_c4")
        units = get_units(attr_str(f["Units"].attrs, "ConstantSet", "iau"))
    if isinstance(centre, str):
        if centre == "origin":
            c = np.zeros(3)
        elif centre == "bh":
            if not len(bh):
                raise ValueError(f"centre: {path} has no BH to centre on")
            c = bh[0]
        elif centre == "densest":
            c = pos[int(np.argmax(rho))]
        else:
            raise ValueError(f"centre: got {centre!r}; choose origin, bh, densest or a "
                             f"point x,y,z")
    else:
        c = np.asarray(centre, dtype=float)
    support = 2.0 * h          # H = 2h (hybrid.kernels), the radius yt's kernels end at
    half = 0.5 * width
    extent = (c[ih] - half, c[ih] + half, c[iv] - half, c[iv] + half)
    depth = pos[:, iax]
    bounds = [*extent, float((depth - support).min()), float((depth + support).max())]
    buff = np.zeros((resolution, resolution))
    mask = np.zeros((resolution, resolution), np.uint8)
    # quantity rho with volume m / rho: the sum is sum_j m_j int W dz [Msun / Rsun^2]
    pixelize_sph_kernel_projection(buff, mask, np.ascontiguousarray(pos[:, ih]),
                                   np.ascontiguousarray(pos[:, iv]),
                                   np.ascontiguousarray(depth), support, m, rho, rho,
                                   bounds, kernel_name=YT_KERNELS[kernel])
    # buff[i, j] is pixel i along the horizontal axis: the image is its transpose. float32:
    # an image to look at, and a run's worth of them is held for the common colour scale
    sigma = (buff.T * (units.msun_g / units.rsun_cm**2)).astype(np.float32)
    names = ("x", "y", "z")
    return ColumnDensityMap(t=t, sigma_g_per_cm2=sigma, extent=extent,
                            axes=(names[ih], names[iv]), bh=bh[:, [ih, iv]],
                            others=others[:, [ih, iv]], label=label)


def default_width(diag: dict | None, snapshot: str | Path) -> float:
    """A map side [Rsun] that holds the BH's and the remnant's tracks (diagnostics bh_x, bh_y,
    and rem_x, rem_y while there is a remnant, hybrid.analysis.plots.remnant_alive) about the
    origin with a margin, or, without them, 99% of the first snapshot's gas."""
    from hybrid.analysis.plots import remnant_alive

    reach = 0.0
    if diag:
        alive = remnant_alive(diag)
        for col in ("bh_x", "bh_y", "rem_x", "rem_y"):
            if col in diag:
                v = diag[col][alive] if col.startswith("rem") else diag[col]
                v = v[np.isfinite(v)]
                if v.size:
                    reach = max(reach, float(np.abs(v).max()))
    if reach <= 0.0:
        with h5py.File(snapshot, "r") as f:
            pos = f["PartType0/Coordinates"][()]
        reach = float(np.percentile(np.abs(pos), 99.0))
    return 2.4 * reach


def colour_range(maps: list[ColumnDensityMap], decades: float = 5.0) -> tuple[float, float]:
    """(vmin, vmax) in g/cm^2 common to ``maps``: the largest pixel and ``decades`` orders of
    magnitude below it."""
    vmax = max(float(m.sigma_g_per_cm2.max()) for m in maps)
    if not vmax > 0.0:
        raise ValueError("the maps hold no gas (every pixel is 0)")
    return vmax * 10.0 ** (-decades), vmax


def map_figure(m: ColumnDensityMap, vmin: float, vmax: float, *, size_px: int = 800,
               cmap: str = "inferno"):
    """The figure of one map: log Sigma on [vmin, vmax] g/cm^2, the BH marked (x) and the
    other point masses (+), the time in the corner. ``size_px`` square pixels at dpi 100, a
    multiple of 16 so that the movie's encoder takes the frames unscaled."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size_px / 100.0, size_px / 100.0), dpi=100)
    ax = fig.add_axes((0.11, 0.08, 0.72, 0.85))
    cax = fig.add_axes((0.85, 0.08, 0.035, 0.85))
    # a pixel no kernel reaches is 0: shown as the scale's lowest colour, not as a hole
    img = np.maximum(m.sigma_g_per_cm2, vmin)
    im = ax.imshow(img, origin="lower", extent=m.extent, cmap=cmap,
                   norm=LogNorm(vmin=vmin, vmax=vmax), interpolation="nearest")
    cb = fig.colorbar(im, cax=cax)
    cb.set_label(r"$\Sigma$ [g cm$^{-2}$]")
    if len(m.bh):
        ax.plot(m.bh[:, 0], m.bh[:, 1], "x", color="cyan", ms=9, mew=2, label="BH")
    if len(m.others):
        ax.plot(m.others[:, 0], m.others[:, 1], "+", color="lime", ms=9, mew=2,
                label="point mass")
    ax.set_xlim(m.extent[0], m.extent[1])
    ax.set_ylim(m.extent[2], m.extent[3])
    ax.set_xlabel(rf"{m.axes[0]} [$R_\odot$]")
    ax.set_ylabel(rf"{m.axes[1]} [$R_\odot$]")
    title = f"t = {m.t:.4g} " + r"$t_{\rm unit}$"
    ax.set_title(f"{m.label}: {title}" if m.label else title)
    return fig


def frame_rgb(fig) -> np.ndarray:
    """The figure rendered to an (h, w, 3) uint8 array (a movie frame)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


def write_maps(maps: list[ColumnDensityMap], paths, vmin: float, vmax: float, *,
               movie: str | Path | None = None, fps: float = 10.0) -> None:
    """Write each map as a PNG at ``paths`` (one each) and, with ``movie``, all of them as
    the frames of an H.264 MP4 (imageio-ffmpeg), every figure drawn once for both; each
    file atomically (hybrid.io.atomic)."""
    from contextlib import ExitStack

    from matplotlib.image import imsave

    from hybrid.io.atomic import atomic_path

    with ExitStack() as stack:
        writer = None
        for m, path in zip(maps, paths):
            rgb = frame_rgb(map_figure(m, vmin, vmax))
            with atomic_path(path) as tmp:
                imsave(tmp, rgb, format="png")
            if movie is not None:
                if writer is None:
                    writer = _movie_writer(stack, movie, rgb.shape, fps)
                writer.send(np.ascontiguousarray(rgb))
        if writer is not None:
            writer.close()


def _movie_writer(stack, path, shape, fps):
    """A started imageio-ffmpeg frame writer into a temporary file that becomes ``path``
    when ``stack`` closes without an error."""
    import imageio_ffmpeg

    from hybrid.io.atomic import atomic_path

    tmp = stack.enter_context(atomic_path(path))
    h, w = shape[:2]
    # the temporary name hides the container from ffmpeg: say it (-f mp4)
    writer = imageio_ffmpeg.write_frames(str(tmp), (w, h), fps=fps, codec="libx264",
                                         pix_fmt_out="yuv420p", macro_block_size=16,
                                         output_params=["-f", "mp4"],
                                         ffmpeg_log_level="error")
    writer.send(None)
    return writer
