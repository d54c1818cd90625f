"""Figures are written as real, non-blank PNG files of the expected size (analysis.plots)."""
import numpy as np
import pytest
from matplotlib.image import imread

from drill_twin.analysis import AnalysisError, spectrum
from drill_twin.analysis.plots import plot_compare, plot_forces, plot_omega, plot_spectrum

OMEGA0 = 14.42  # nominal bit speed [rad/s]
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def run():
    t = np.arange(60000) * 1e-3  # 60 s at 1 kHz
    omega = OMEGA0 * (1 + 0.4 * np.sin(2 * np.pi * 0.4534 * t)) + np.sin(2 * np.pi * 7.4 * t)
    return t, omega


def _assert_png(path, width_in, height_in, dpi=120):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 5000  # axes, labels and a line: tens of kB; an empty canvas is ~2 kB
    img = imread(path)
    # Constrained layout keeps the requested size: 8 x 4.5 in at 120 dpi = 960 x 540 pixels.
    assert img.shape[:2] == (round(height_in * dpi), round(width_in * dpi))
    assert float(img[..., :3].std()) > 0.01  # not a blank canvas


def test_plot_omega_full_and_zoom(tmp_path, run):
    t, omega = run
    full = plot_omega(t, omega, tmp_path / 'omega.png', omega_nominal=OMEGA0,
                      title='M2, α = 1.00: bit speed')
    zoom = plot_omega(t, omega, tmp_path / 'sub' / 'omega_zoom.png', omega_nominal=OMEGA0,
                      title='M2, α = 1.00: bit speed, 0-10 s', t_range=(0.0, 10.0))
    _assert_png(full, 8.0, 4.5)
    _assert_png(zoom, 8.0, 4.5)
    assert full.read_bytes() != zoom.read_bytes()


def test_plot_compare_overlays_runs(tmp_path, run):
    t, omega = run
    other = OMEGA0 * (1 + 0.8 * np.sin(2 * np.pi * 0.45 * t))
    out = plot_compare([('C1-A (M1)', t, other), ('C1-B (M2, α = 1.00)', t, omega)],
                       tmp_path / 'compare.png', omega_nominal=OMEGA0, title='Simulation C1',
                       t_range=(0.0, 10.0))
    _assert_png(out, 8.0, 4.5)
    with pytest.raises(AnalysisError, match='runs'):
        plot_compare([], tmp_path / 'none.png', omega_nominal=OMEGA0, title='empty')


def test_plot_spectrum_single_and_overlay(tmp_path, run):
    t, omega = run
    spec = spectrum(t, omega, t_start=20.0)
    one = plot_spectrum(spec, tmp_path / 'fft.png', f_max=20.0, title='M2, α = 1.00: FFT of ω')
    two = plot_spectrum([spec, spectrum(t, 0.5 * omega, t_start=20.0)], tmp_path / 'fft2.png',
                        f_max=2.0, title='FFT of ω, 0-2 Hz', labels=['M2', 'M1'])
    _assert_png(one, 8.0, 4.5)
    _assert_png(two, 8.0, 4.5)
    with pytest.raises(AnalysisError, match='labels'):
        plot_spectrum([spec, spec], tmp_path / 'bad.png', title='x', labels=['only one'])
    with pytest.raises(AnalysisError, match='Spectrum'):
        plot_spectrum([], tmp_path / 'bad.png', title='x')


def test_plot_forces(tmp_path, run):
    t, omega = run
    W = 172e3 * (1 + 0.1 * np.sin(2 * np.pi * 0.45 * t))
    T = 1.6e3 * (1 + 0.3 * np.sin(2 * np.pi * 0.45 * t))
    out = plot_forces(t, W, T, tmp_path / 'forces.png', 'M1: weight and torque on bit')
    _assert_png(out, 8.0, 6.0)
    with pytest.raises(AnalysisError, match='T: has'):
        plot_forces(t, W, T[:10], tmp_path / 'bad.png', 'x')
    with pytest.raises(AnalysisError, match='t_range'):
        plot_forces(t, W, T, tmp_path / 'bad.png', 'x', t_range=(100.0, 200.0))
