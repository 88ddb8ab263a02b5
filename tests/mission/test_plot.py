"""Plot files: valid ones load, bad ones are refused with the file and the problem."""

import json

import pytest

from mission.plot import PlotError, plot_geojson, read_plot

RING = [
    [-92.3200, 38.9410],
    [-92.3195, 38.9410],
    [-92.3195, 38.9414],
    [-92.3200, 38.9414],
    [-92.3200, 38.9410],
]
PROPS = {
    "name": "north",
    "crop": "maize",
    "row_spacing_m": 0.762,
    "seed_spacing_m": 0.18,
    "stalk_diameter_m": 0.045,
}


def _write(tmp_path, ring=RING, **props):
    f = {
        "type": "Feature",
        "properties": {**PROPS, **props},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }
    p = tmp_path / "plot.geojson"
    p.write_text(json.dumps(f))
    return p


def test_valid_plot_round_trip(tmp_path):
    plot = read_plot(_write(tmp_path, row_azimuth_deg=12.5))
    assert plot.row_spacing_m == 0.762 and plot.row_azimuth_deg == 12.5
    assert 1500 < plot.area_m2 < 2500
    assert plot_geojson(plot)["properties"]["seed_spacing_m"] == 0.18


@pytest.mark.parametrize(
    "ring,props,message",
    [
        (RING[:-1], {}, "closed"),
        ([RING[0], RING[2], RING[1], RING[3], RING[0]], {}, "crosses itself"),
        (RING, {"row_spacing_m": -0.7}, "row_spacing_m = -0.7 is outside"),
        (RING, {"seed_spacing_m": "wide"}, "not a number"),
        (RING, {"stalk_diameter_m": 0.19, "seed_spacing_m": 0.18}, "outside|smaller"),
        ([[0, 0], [1e-7, 0], [1e-7, 1e-7], [0, 0]], {}, "area"),
    ],
)
def test_bad_plots(tmp_path, ring, props, message):
    with pytest.raises(PlotError, match=message) as err:
        read_plot(_write(tmp_path, ring, **props))
    assert "plot.geojson" in str(err.value)


def test_missing_and_garbage_files(tmp_path):
    with pytest.raises(PlotError, match="no such file"):
        read_plot(tmp_path / "nope.geojson")
    (tmp_path / "g.geojson").write_text("{not json")
    with pytest.raises(PlotError, match="not a JSON"):
        read_plot(tmp_path / "g.geojson")
