"""hybrid plot: every figure of a finished coupled run is written and is a real image; the
column-density maps integrate each kernel over its true support (H = 2h) and hold the mass;
yt_load's projections agree with the maps; bad arguments exit 2 and write nothing."""
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import quad

pytest.importorskip("matplotlib")
yt = pytest.importorskip("yt", reason="yt is part of the dev install")
imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="part of the dev install")

import hybrid  # noqa: E402
from hybrid.analysis import maps  # noqa: E402
from hybrid.cli import PLOTS, main  # noqa: E402
from hybrid.io import yt_load  # noqa: E402
from hybrid.io.diagnostics import read_diagnostics  # noqa: E402
from hybrid.io.snapshot import write_snapshot  # noqa: E402
from hybrid.kernels import KERNEL_IDS, kernel_w_np  # noqa: E402
from hybrid.units import get_units  # noqa: E402

SCENES = Path(__file__).resolve().parents[2] / "data" / "scenes"
# a BH through a small star (tests/unit/test_resume.py's coupled case) with PK feedback at
# alpha_E = 100, so that every time series of the figures is non-zero
COUPLED = ["star.n_particles=300", "star.relax=false", "orbit.periastron=1.0",
           "orbit.separation=2.0", "accretion.model=PK", "accretion.alpha_edd=100",
           "run.t_end=0.2", "output.diagnostics_dt=0.02", "output.snapshot_dt=0.1"]


@pytest.fixture(scope="module")
def coupled_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot") / "pk"
    scene = hybrid.Scene.from_toml(SCENES / "thesis.toml", COUPLED)
    hybrid.Simulation(scene, out).run()
    return out


def _is_image(path: Path) -> np.ndarray:
    """The PNG's pixels, after checking that it is a picture and not a blank canvas."""
    from matplotlib.image import imread

    assert path.is_file(), path
    img = imread(path)
    assert img.ndim == 3 and min(img.shape[:2]) >= 100, (path, img.shape)
    colours = np.unique(img[..., :3].reshape(-1, 3), axis=0)
    assert len(colours) > 20, f"{path}: {len(colours)} colours, a blank figure"
    return img


def test_plot_writes_every_figure_of_a_coupled_run(coupled_run, tmp_path, capsys):
    d = read_diagnostics(coupled_run / "diagnostics.csv")
    for col in ("n_fb", "mdot_bondi", "mdot_edd", "edot_fb", "m_bound_bh"):
        assert np.any(d[col] > 0), f"the test run has no {col}: it would not test the figure"
    out = tmp_path / "plots"
    assert main(["plot", str(coupled_run), "--out", str(out), "--movie",
                 "--resolution", "64"]) == 0
    for name in PLOTS[:-1]:
        _is_image(out / f"{name}.png")
    snaps = sorted((coupled_run / "snapshots").glob("snap_*.h5"))
    assert len(snaps) == 3          # t = 0, 0.1, 0.2
    for s in snaps:
        _is_image(out / "maps" / f"{s.stem}.png")
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / "maps.mp4"))
    assert frames == len(snaps)
    assert not list(out.rglob(".*.tmp")), "a temporary file was left behind"


def test_plot_overlays_runs_and_defaults_to_the_run_directory(coupled_run, tmp_path):
    out = tmp_path / "compare"
    assert main(["plot", str(coupled_run), str(coupled_run), "--labels", "a", "b",
                 "--out", str(out), "--what", "energy,rates"]) == 0
    one = _is_image(out / "rates.png")
    assert main(["plot", str(coupled_run), "--out", str(tmp_path / "single"),
                 "--what", "rates"]) == 0
    # one column of panels per run (the thesis's layout of Figs. 4.4-4.5)
    assert one.shape[1] > 1.5 * _is_image(tmp_path / "single" / "rates.png").shape[1]
    assert not (out / "n_fb.png").exists()      # only what --what asked for


@pytest.mark.parametrize("args, key", [
    (["--what", "energy,spectra"], "--what"),
    (["--labels", "a", "b"], "--labels"),
    (["--resolution", "4"], "--resolution"),
    (["--width", "-1"], "--width"),
    (["--centre", "1,2"], "--centre"),
    (["--decades", "0"], "--decades"),
])
def test_plot_refuses_bad_arguments(coupled_run, tmp_path, capsys, args, key):
    out = tmp_path / "p"
    assert main(["plot", str(coupled_run), "--out", str(out)] + args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {key}"), err
    assert not out.exists()


def test_plot_refuses_what_is_not_a_run(coupled_run, tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert main(["plot", str(coupled_run), str(coupled_run)]) == 2     # two runs, no --out
    assert capsys.readouterr().err.startswith("error: --out")
    # two runs under one label would write their maps into one folder
    assert main(["plot", str(coupled_run), str(coupled_run), "--labels", "a", "a", "--out",
                 str(tmp_path / "p")]) == 2
    assert capsys.readouterr().err.startswith("error: --labels")
    assert not (tmp_path / "p").exists()
    assert not (coupled_run / "plots").exists()


def _one_particle(path, h=0.5, m=2.0, pos=(0.3, -0.2, 0.1)):
    units = get_units("iau")
    gas = SimpleNamespace(n=1, pos=np.array([pos]), vel=np.zeros((1, 3)), mass=np.array([m]),
                          ids=np.array([1]), u=np.array([1.0]), rho=np.array([1.0]),
                          h=np.array([h]), mu=np.array([0.6]), du_fb=np.zeros(1))
    write_snapshot(path, time=0.0, units=units, gas=gas)
    return units


def test_a_particle_is_spread_over_its_support_2h_with_the_kernels_column(tmp_path):
    """One particle of smoothing length h: Sigma(R) = m int W(sqrt(R^2 + z^2), h) dz, zero
    beyond R = 2h (hybrid.kernels' support; yt's own convention would end it at h), and
    the map holds the mass m."""
    h, m, x0 = 0.5, 2.0, np.array([0.3, -0.2, 0.1])
    units = _one_particle(tmp_path / "one.h5", h=h, m=m, pos=x0)
    width, n = 3.0, 150
    mp = maps.column_density(tmp_path / "one.h5", width=width, resolution=n)
    sigma = mp.sigma_g_per_cm2 / (units.msun_g / units.rsun_cm**2)      # Msun / Rsun^2
    centres = -0.5 * width + (np.arange(n) + 0.5) * width / n
    X, Y = np.meshgrid(centres, centres)            # image rows are y, columns x
    R = np.hypot(X - x0[0], Y - x0[1])
    assert np.all(sigma[R > 2 * h * 1.02] == 0.0)
    assert np.all(sigma[R < 2 * h * 0.9] > 0.0)
    kid = KERNEL_IDS["wendland_c4"]

    def column(r):
        zmax = np.sqrt(max(4 * h * h - r * r, 0.0))
        return 2 * m * quad(lambda z: kernel_w_np(np.array([np.hypot(r, z)]), h, kid)[0],
                            0.0, zmax)[0]

    for r in (0.0, 0.3, 0.6, 0.9):
        k = np.argmin(np.abs(R - r))
        np.testing.assert_allclose(sigma.flat[k], column(R.flat[k]), rtol=2e-2,
                                   err_msg=f"R = {R.flat[k]:.3f}")
    np.testing.assert_allclose(sigma.sum() * (width / n) ** 2, m, rtol=2e-3)


def test_yt_load_projects_as_the_maps(coupled_run):
    """yt_load sets the units, the kernel and the support H = 2h: yt's own projection of a
    snapshot whose gas lies inside the window gives the maps' column density."""
    snap = coupled_run / "snapshots" / "snap_0000.h5"
    width, n = 16.0, 64
    mp = maps.column_density(snap, width=width, resolution=n)
    ds = yt_load(snap)
    assert ds.kernel_name == "wendland4"
    frb = ds.proj(("gas", "density"), 2).to_frb((width, "code_length"), n,
                                                center=ds.arr([0.0, 0.0, 0.0], "code_length"))
    got = frb["gas", "density"].to("g/cm**2").d
    assert mp.sigma_g_per_cm2.max() > 0
    np.testing.assert_allclose(got.sum(), mp.sigma_g_per_cm2.sum(), rtol=1e-3)
    np.testing.assert_allclose(got, mp.sigma_g_per_cm2, rtol=2e-2,
                               atol=1e-3 * mp.sigma_g_per_cm2.max())
