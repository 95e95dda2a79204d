"""Tests of jaxbez.plotting: shapes, colours and labels, limits, zoom (Agg backend)."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from jaxbez import plotting, scenarios

# Three straight 3D paths of degree 5, evenly spaced control points: speed |pf - p0| / T.
STARTS = np.array([[0.0, 0.0, 0.0], [0.0, 500.0, 0.0], [0.0, 1000.0, 50.0]])
ENDS = STARTS + np.array([6000.0, 800.0, 0.0])
LINES = STARTS[:, None] + np.linspace(0, 1, 6)[None, :, None] * (ENDS - STARTS)[:, None]


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def test_curves_one_or_several_with_colours_and_labels():
    ax = plotting.plot_curve(LINES[0, :, :2], label="one", color="k")
    assert ax.lines[0].get_label() == "one"
    ax = plotting.plot_curve(LINES, color=["r", "g", "b"], control_polygon=False)
    curves = [line for line in ax.lines if not line.get_label().startswith("_")]
    assert [line.get_label() for line in curves] == ["UAV 1", "UAV 2", "UAV 3"]
    assert [line.get_color() for line in curves] == ["r", "g", "b"]
    np.testing.assert_allclose(curves[2].get_ydata()[[0, -1]], [1000.0, 1800.0])


def test_speed_bounds_for_a_scenario_hold_the_closed_form_speed():
    ax = plotting.plot_speed_bounds(LINES, 400.0, label=["a", "b", "c"])
    assert len(ax.lines) == 3
    expected = np.linalg.norm(ENDS - STARTS, axis=-1) / 400.0
    for line, speed in zip(ax.lines, expected, strict=True):
        np.testing.assert_allclose(line.get_ydata(), speed, rtol=1e-12)
        assert line.get_xdata()[-1] == 400.0
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["a", "certified enclosure", "b", "c"]


@pytest.mark.parametrize(
    ("function", "ctrl", "message"),
    [
        (plotting.plot_curve, np.zeros(4), r"plot_curve draws one path .* got shape \(4,\)"),
        (plotting.plot_curve, np.zeros((3, 6, 4)), r"got shape \(3, 6, 4\)"),
        (plotting.plot_paths_3d, LINES[..., :2], r"plot_paths_3d draws .* d in \(3,\)"),
        (plotting.plot_curve, LINES.astype(str), "must be real numbers"),
    ],
)
def test_bad_shapes_are_explained(function, ctrl, message):
    with pytest.raises(ValueError, match=message):
        function(ctrl)


def test_colour_and_label_lists_must_match_the_paths():
    with pytest.raises(ValueError, match="color has 2 entries for 3 paths"):
        plotting.plot_curve(LINES, color=["r", "g"])
    with pytest.raises(ValueError, match="label has 4 entries for 3 paths"):
        plotting.plot_speed_bounds(LINES, 400.0, label=list("abcd"))
    ax = plotting.plot_curve(LINES, color=(0.1, 0.2, 0.3), label="path")  # one RGB for all
    labels = [line.get_label() for line in ax.lines if not line.get_label().startswith("_")]
    assert labels == ["path 1", "path 2", "path 3"]


def test_profiles_draw_every_vehicle_and_the_limits():
    scen = scenarios.generate(0, 2, "paper")[0]
    top, bottom = plotting.plot_profiles(LINES, scen)
    speeds = [line for line in top.lines if line.get_label().startswith("UAV")]
    assert len(speeds) == 3 and len(bottom.lines) == 4  # three vehicles and max_accel
    np.testing.assert_allclose(bottom.lines[0].get_ydata(), 0.0, atol=1e-12)  # straight
    limits = sorted(line.get_ydata()[0] for line in top.lines if line.get_label()[0] == "_")
    assert limits == [10.0, 40.0]
    assert bottom.lines[-1].get_ydata()[0] == 0.8
    with pytest.raises(ValueError, match=r"takes one scenario; got batch shape \(2,\)"):
        plotting.plot_profiles(LINES, scenarios.generate(0, 2, "paper"))


def test_paths_3d_zoom_to_the_paths_with_the_airspace_inset():
    ax = plotting.plot_paths_3d(LINES, radius=8000.0)
    low, high = ax.get_xlim()
    assert -1000.0 < low < 0.0 and 6000.0 < high < 7000.0  # the paths, not the 16 km sphere
    assert len(ax.child_axes) == 1  # the inset with the sphere
    full = plotting.plot_paths_3d(LINES, radius=8000.0, zoom=False)
    assert full.get_xlim()[1] >= 7900.0 and not full.child_axes


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_the_airspace_inset_covers_no_tick_label_nor_the_title_and_allows_tight_layout():
    import warnings

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    plotting.plot_paths_3d(LINES, radius=8000.0, ax=ax)
    ax.set_title("a title as long as the paper's figure has for its run")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # tight_layout warned of an incompatible inset
        fig.tight_layout()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    inset = ax.child_axes[0].get_window_extent(renderer)
    texts = [ax.title]
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        texts += [t for t in axis.get_ticklabels() if t.get_text()]
    texts += [t for t in ax.texts if t.get_text()]  # the z label
    covered = [t.get_text() for t in texts if _overlaps(inset, t.get_window_extent(renderer))]
    assert not covered, f"the inset covers {covered}"
    assert "z (m)" in [t.get_text() for t in ax.texts] + [ax.get_zlabel()]


def test_plot_curve_labels_the_axes_and_marks_the_ends():
    ax = plotting.plot_curve(LINES)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
    entries = [t.get_text() for t in ax.get_legend().get_texts()]
    assert entries == ["UAV 1", "UAV 2", "UAV 3", "start", "end"]
    starts = [line for line in ax.lines if line.get_marker() == "o" and len(line.get_xdata()) == 1]
    np.testing.assert_allclose([line.get_xdata()[0] for line in starts], LINES[:, 0, 0])
    # One curve per call (as `jaxbez demo` draws them): the colour cycle tells them apart,
    # the legend has one entry each.
    _, ax = plt.subplots()
    for k, curve in enumerate(LINES):
        plotting.plot_curve(curve, ax=ax, label=f"path {k + 1}")
    curves = [line for line in ax.lines if line.get_label().startswith("path")]
    assert len({line.get_color() for line in curves}) == 3
    entries = [t.get_text() for t in ax.get_legend().get_texts()]
    assert entries == ["path 1", "path 2", "path 3", "start", "end"]


def test_flights_draw_each_plan_and_every_draw_in_its_colour():
    flown = LINES[:, None, :, :] + np.array([0.0, 20.0, 0.0]) * np.arange(2)[None, :, None, None]
    ax = plotting.plot_flights(LINES, flown)
    planned = [line for line in ax.lines if line.get_label().endswith("planned")]
    drawn = [line for line in ax.lines if line.get_linestyle() == "-" and len(line.get_xdata()) > 1]
    assert len(planned) == 3 and len(drawn) == 3 * 2
    np.testing.assert_allclose(planned[1].get_ydata()[[0, -1]], [500.0, 1300.0])
    np.testing.assert_allclose(drawn[1].get_ydata(), LINES[0, :, 1] + 20.0)  # vehicle 0, draw 1
    assert drawn[2].get_color() == planned[1].get_color()
    with pytest.raises(ValueError, match="planned must be"):
        plotting.plot_flights(LINES, flown[:2])


def test_flown_separation_histograms_per_condition_and_the_limit():
    rng = np.random.default_rng(0)
    ax = plotting.plot_flown_separation(
        {"5 m/s": rng.normal(58.0, 3.0, 200), "10 m/s": rng.normal(50.0, 8.0, 200)},
        np.full(20, 60.0),
        60.0,
    )
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["planned", "5 m/s", "10 m/s"]
    assert ax.lines[0].get_xdata()[0] == 60.0  # the E_min line
    with pytest.raises(ValueError, match="no finite separation"):
        plotting.plot_flown_separation({"a": [np.nan]}, [np.nan], 60.0)


# -- fleets -----------------------------------------------------------------------------


def _ring(m=24, radius=3000.0):
    """``m`` straight paths on a ring, each to the opposite point, at one height each."""
    angle = 2 * np.pi * np.arange(m) / m
    start = np.stack([radius * np.cos(angle), radius * np.sin(angle), 70.0 * np.arange(m)], -1)
    final = start * np.array([-1.0, -1.0, 1.0])
    s = np.linspace(0.0, 1.0, 6)[None, :, None]
    return start[:, None] + s * (final - start)[:, None]


def test_fleet_top_view_colours_every_vehicle_from_the_colormap():
    ctrl = _ring()
    ax = plotting.plot_fleet(ctrl)
    lines = ax.get_lines()
    assert len(lines) == 24
    colours = {tuple(np.round(line.get_color(), 6)) for line in lines}
    assert len(colours) == 24  # one colour each, no legend of 24 entries
    assert ax.get_legend() is None
    assert len(ax.figure.axes) == 2  # the colour bar
    np.testing.assert_allclose(lines[0].get_xydata()[0], ctrl[0, 0, :2])
    np.testing.assert_allclose(lines[0].get_xydata()[-1], ctrl[0, -1, :2])


def test_pair_distance_matrix_is_the_certified_closest_approach_of_each_pair():
    ctrl = _ring(m=6)
    ax = plotting.plot_pair_distances(ctrl, 60.0, separation="temporal")
    shown = np.asarray(ax.get_images()[0].get_array())
    # All pass the centre at s = 1/2, 70 m apart per step in height: |i - j| * 70 m.
    expected = 70.0 * np.abs(np.arange(6)[:, None] - np.arange(6)[None, :]).astype(float)
    off = ~np.eye(6, dtype=bool)
    np.testing.assert_allclose(shown[off], expected[off], atol=1e-3)
    assert np.all(shown[off] <= expected[off] + 1e-9)  # lower bounds
    assert ": 70.0 m (E_min 60 m)" in ax.get_title()  # a neighbouring pair (all tie)
    # The spatial matrix of the same paths: they cross above one another, so the same.
    spatial = plotting.plot_pair_distances(ctrl, 60.0, separation="spatial", ax=plt.figure().gca())
    np.testing.assert_allclose(
        np.asarray(spatial.get_images()[0].get_array())[off], expected[off], atol=1e-2
    )
    with pytest.raises(ValueError, match="separation must be"):
        plotting.plot_pair_distances(ctrl, 60.0, separation="both")


def test_profile_bands_span_every_vehicles_speed():
    scen = scenarios.generate(0, 1, "crossing", num_vehicles=24)[0]
    ctrl = _ring()
    top, bottom = plotting.plot_profile_bands(ctrl, scen)
    speeds = np.linalg.norm(ctrl[:, -1] - ctrl[:, 0], axis=-1) / float(scen.duration)
    band = top.collections[0].get_paths()[0].vertices[:, 1]  # all vehicles: min..max
    assert band.min() == pytest.approx(speeds.min(), rel=1e-9)
    assert band.max() == pytest.approx(speeds.max(), rel=1e-9)
    assert len(top.get_lines()) == 3  # the median and two limits
    assert bottom.get_ylabel() == "acceleration (m/s^2)"
    with pytest.raises(ValueError, match="takes one scenario"):
        plotting.plot_profile_bands(ctrl, scenarios.generate(0, 2, "crossing", num_vehicles=24))
