"""Report figures people can read (issue #16): the plotting convention and the rendered map.

The rendered order map of a simulated LPM run-up is read back pixel by pixel (colour → dB
through the colour map's table): the column of each mesh harmonic's dominant ring-sensor line
must stand well above its neighbour columns over the whole speed range.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from epicycle.apps import plot_convention as pc
from epicycle.apps import report
from epicycle.config import GearboxConfig
from epicycle.kinematics import GearTrain

matplotlib = pytest.importorskip("matplotlib")


def test_db_re_max_clips_the_dynamic_range() -> None:
    amp = np.array([[1.0, 1e-2, 1e-5], [np.nan, 0.5, 0.0]])
    db, vmin, vmax = pc.db_re_max(amp)
    assert vmax == pytest.approx(0.0)
    assert vmin == pytest.approx(-60.0)
    np.testing.assert_allclose(db[0], [0.0, -40.0, -60.0])
    assert np.isnan(db[1, 0])
    assert db[1, 2] == pytest.approx(-60.0)


def test_peak_hold_keeps_a_one_bin_line() -> None:
    orders = np.arange(10_000) / 16.0
    amp = np.full((3, orders.size), 1e-3)
    amp[:, 1043] = 1.0  # order 65.1875, one bin wide
    o, a = pc.peak_hold_columns(orders, amp, max_columns=1000)
    assert a.shape == (3, 1000)
    k = int(np.argmax(a[0]))
    assert a[0, k] == 1.0
    assert abs(o[k] - 65.1875) < 10 / 16  # the column that covers it
    assert np.count_nonzero(a[0] == 1.0) == 1
    # a plain stride (what a renderer does with too many columns) would drop it
    assert amp[0, ::10].max() == pytest.approx(1e-3)


def test_kinematic_marks_of_the_bench(bench_config: GearboxConfig) -> None:
    train = GearTrain.from_config(bench_config)
    marks = {round(m.order, 6): m.label for m in pc.kinematic_marks(train, "carrier", 205.0)}
    assert marks == {65.0: "M", 66.0: "M+1", 129.0: "2M−1", 130.0: "2M", 195.0: "3M"}
    merged = pc.merge_close(pc.kinematic_marks(train, "carrier", 205.0), 2.0)
    assert [m.label for m in merged] == ["M, M+1", "2M−1, 2M", "3M"]
    sun = pc.sideband_marks(train, "carrier", 66.0, pc.zoom_span(train, "carrier"))
    sun_step = float(train.orders("carrier")["sun"] or 0.0)
    assert {m.label for m in sun if m.kind == "sun"} == {"-1 sun", "+1 sun"}
    assert min(abs(m.order - (66.0 + sun_step)) for m in sun) < 1e-9


def _column_db(fig, ax, order: float, rgba: np.ndarray, vmin: float, vmax: float) -> float:  # type: ignore[no-untyped-def]
    """Median over the image rows of the dB read back from the pixel column at ``order``."""
    height = rgba.shape[0]
    x0, y0 = ax.transData.transform((order, ax.get_ylim()[0]))
    _, y1 = ax.transData.transform((order, ax.get_ylim()[1]))
    col = round(x0)
    rows = slice(int(height - y1) + 2, int(height - y0) - 2)
    pixels = rgba[rows, col - 1 : col + 2, :3].astype(float) / 255.0
    lut = matplotlib.colormaps[pc.COLOUR_MAP](np.linspace(0.0, 1.0, 256))[:, :3]
    index = np.argmin(((pixels[..., None, :] - lut) ** 2).sum(axis=-1), axis=-1)
    db = vmin + (vmax - vmin) * index / 255.0
    return float(np.median(db.max(axis=1)))  # the brightest of the 3 pixels in each row


@pytest.mark.slow
def test_rendered_order_map_of_a_run_up_shows_the_mesh_lines(
    bench_config: GearboxConfig, tmp_path: Path
) -> None:
    from epicycle.apps.orders import analyse_orders
    from epicycle.apps.report_figures import display_order_map
    from epicycle.models import simulate

    rec = simulate(
        bench_config, regime="run-up", rpm_from=900.0, rpm_to=1500.0, load_nm=300.0,
        duration_s=12.0, noise_snr_db=30.0, seed=3,
    )  # fmt: skip
    result = analyse_orders(rec, bench_config)
    assert result.order_map is not None
    omap = display_order_map(result.order_map)
    train = GearTrain.from_config(bench_config)
    marks = pc.kinematic_marks(train, "carrier", float(omap.orders[-1]))
    fig = report.render_order_map(omap.orders, omap.rpm, omap.amplitude, "carrier", marks)
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    ax = fig.axes[0]
    _, vmin, vmax = pc.db_re_max(omap.amplitude)
    fig.savefig(tmp_path / "map.png")  # kept for a look when it fails
    for line in (66.0, 129.0, 195.0):  # the dominant ring-sensor line of each mesh harmonic
        on = _column_db(fig, ax, line, rgba, vmin, vmax)
        off = [_column_db(fig, ax, line + d, rgba, vmin, vmax) for d in (-6, -4.5, 4.5, 6)]
        assert on - float(np.median(off)) > 12.0, (line, on, off)  # measured 17–29 dB
