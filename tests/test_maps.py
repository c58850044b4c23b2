"""ROS occupancy maps and shapely inputs (docs/contract.md §14): load_ros_map covers exactly the occupied
cells (a property over random grids, PGM and PNG, negate, thresholds, unknown cells, yaw), clear errors,
shapely polygons accepted in a world model."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import safety as S
from safety.maps import occupancy_rectangles, read_pgm


def _write_map(folder: Path, img: np.ndarray, *, fmt="pgm", res=0.05, origin=(1.0, -2.0, 0.0), negate=0,
               occ=0.65, free=0.196, mode=None, extra="") -> Path:
    H, W = img.shape
    if fmt == "pgm":
        (folder / "map.pgm").write_bytes(f"P5\n# a comment\n{W} {H}\n255\n".encode() + img.astype(np.uint8).tobytes())
    else:
        from PIL import Image
        Image.fromarray(img.astype(np.uint8), mode="L").save(folder / "map.png")
    text = (f"image: map.{fmt}\nresolution: {res}\norigin: [{origin[0]}, {origin[1]}, {origin[2]}]\n"
            f"negate: {negate}\noccupied_thresh: {occ}\nfree_thresh: {free}\n" + (f"mode: {mode}\n" if mode else "") + extra)
    (folder / "map.yaml").write_text(text)
    return folder / "map.yaml"


def _raster(m: S.OccupancyMap) -> np.ndarray:
    out = np.zeros(m.occupied.shape, bool)
    for r0, r1, c0, c1 in m.rectangles:
        assert not out[r0:r1, c0:c1].any()                   # the rectangles do not overlap
        out[r0:r1, c0:c1] = True
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.data(), st.sampled_from(["pgm", "png"]), st.booleans())
def test_every_occupied_cell_is_covered_and_no_free_cell(tmp_path_factory, h, w, data, fmt, negate):
    folder = tmp_path_factory.mktemp("map")
    # 0 = occupied, 254 = free, 205 = unknown in the usual (negate 0) encoding
    cells = np.array(data.draw(st.lists(st.lists(st.sampled_from([0, 254, 205]), min_size=w, max_size=w),
                                        min_size=h, max_size=h)))
    img = 255 - cells if negate else cells
    m = S.load_ros_map(_write_map(folder, img, fmt=fmt, negate=int(negate)))
    occ = cells == 0
    assert np.array_equal(m.occupied, occ) and np.array_equal(_raster(m), occ)
    # the polygons in metres: every occupied cell's centre inside one, every free cell's centre in none
    for r in range(h):
        for c in range(w):
            x, y = m.cell_centre(r, c)
            inside = any(p.signed_distances([[x, y]])[0] < 0 for p in m.polygons)
            assert inside == occ[r, c]
    unk = S.load_ros_map(_write_map(folder, img, fmt=fmt, negate=int(negate)), unknown_occupied=True)
    assert np.array_equal(unk.occupied, cells != 254)


def test_geometry_in_metres_and_yaw(tmp_path):
    img = np.full((4, 6), 254)
    img[0, 5] = 0                                             # top-right cell
    m = S.load_ros_map(_write_map(tmp_path, img, res=0.5, origin=(10.0, 20.0, 0.0)))
    (p,) = m.polygons
    assert np.allclose(sorted(map(tuple, p.vertices)), sorted([(12.5, 21.5), (13.0, 21.5), (13.0, 22.0), (12.5, 22.0)]))
    r = S.load_ros_map(_write_map(tmp_path, img, res=0.5, origin=(0.0, 0.0, math.pi / 2)))
    (q,) = r.polygons
    # rotated a quarter turn about the origin: (u, v) -> (-v, u)
    assert np.allclose(sorted(map(tuple, q.vertices)), sorted([(-1.5, 2.5), (-1.5, 3.0), (-2.0, 3.0), (-2.0, 2.5)]))


def test_scale_and_raw_modes_and_16_bit_pgm(tmp_path):
    img = np.array([[0, 100, 200, 255]])
    assert S.load_ros_map(_write_map(tmp_path, img, mode="scale")).occupied.tolist() == [[True, False, False, False]]
    assert S.load_ros_map(_write_map(tmp_path, img, mode="raw")).occupied.tolist() == [[False, True, True, True]]
    (tmp_path / "b.pgm").write_bytes(b"P5 2 1 65535\n" + np.array([0, 65535], ">u2").tobytes())
    img, maxval = read_pgm(tmp_path / "b.pgm")
    assert img.tolist() == [[0, 65535]] and maxval == 65535
    (tmp_path / "c.pgm").write_text("P2\n2 2\n255\n0 255\n255 0\n")
    assert read_pgm(tmp_path / "c.pgm")[0].tolist() == [[0, 255], [255, 0]]
    (tmp_path / "d.pgm").write_text("P2\n2 1\n100\n150 -20\n")        # values outside 0 .. maxval
    with pytest.raises(S.InvalidInputError, match="maxval"):
        read_pgm(tmp_path / "d.pgm")


def _yaml(folder, image, negate=0):
    (folder / "m.yaml").write_text(f"image: {image}\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: {negate}\n"
                                   "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return folder / "m.yaml"


def test_16_bit_colour_and_translucent_images_read_as_ros_does(tmp_path):
    """(Found by an adversarial read: a 16-bit PNG was clipped to 8 bits and its walls vanished; colour
    pixels were luminance-weighted; alpha was dropped; a 16-bit PGM with negate rounded towards free.)"""
    from PIL import Image
    v16 = np.array([[10000, 65535], [42600, 0]], dtype=np.uint16)      # p = 0.847, 0, 0.35, 1
    Image.fromarray(v16).save(tmp_path / "w16.png")
    assert S.load_ros_map(_yaml(tmp_path, "w16.png")).occupied.tolist() == [[True, False], [False, True]]
    rgb = np.zeros((1, 2, 3), np.uint8)
    rgb[0, 0] = (0, 255, 0)                                            # mean 85: p = 0.667, occupied
    rgb[0, 1] = (255, 255, 255)
    Image.fromarray(rgb, "RGB").save(tmp_path / "rgb.png")
    assert S.load_ros_map(_yaml(tmp_path, "rgb.png")).occupied.tolist() == [[True, False]]
    rgba = np.full((1, 2, 4), 255, np.uint8)
    rgba[0, 0, 3] = 0                                                  # a transparent white pixel: unknown
    Image.fromarray(rgba, "RGBA").save(tmp_path / "a.png")
    assert S.load_ros_map(_yaml(tmp_path, "a.png")).occupied.tolist() == [[False, False]]
    assert S.load_ros_map(_yaml(tmp_path, "a.png"), unknown_occupied=True).occupied.tolist() == [[True, False]]
    (tmp_path / "n.pgm").write_bytes(b"P5 1 1 65535\n" + np.array([42600], ">u2").tobytes())
    # negate: p = 42600 / 65535 = 0.650034 > 0.65: occupied (8-bit rounding had made it free)
    assert S.load_ros_map(_yaml(tmp_path, "n.pgm", negate=1)).occupied.tolist() == [[True]]


@pytest.mark.parametrize("yaml_text, field", [
    ("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
     "map YAML image"),
    ("image: map.pgm\nresolution: [0.05\n", "map YAML"),
    ("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n"
     "mode: fancy\n", "map YAML mode"),
    ("image: map.pgm\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n", "map YAML resolution"),
    ("image: map.pgm\nresolution: -1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
     "map YAML resolution"),
    ("image: map.pgm\nresolution: 0.05\norigin: [0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
     "map YAML origin"),
    ("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 2\noccupied_thresh: 0.65\nfree_thresh: 0.2\n",
     "map YAML negate"),
    ("image: map.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.1\nfree_thresh: 0.2\n",
     "map YAML thresholds"),
    ("- a list\n", "map YAML"),
])
def test_bad_maps_say_what_is_wrong(tmp_path, yaml_text, field):
    (tmp_path / "map.pgm").write_bytes(b"P5 1 1 255\n\x00")
    (tmp_path / "map.yaml").write_text(yaml_text)
    with pytest.raises(S.InvalidInputError) as e:
        S.load_ros_map(tmp_path / "map.yaml")
    assert e.value.field == field


def test_missing_yaml_and_bad_image(tmp_path):
    with pytest.raises(S.InvalidInputError):
        S.load_ros_map(tmp_path / "none.yaml")
    _write_map(tmp_path, np.zeros((2, 2)))
    (tmp_path / "map.pgm").write_bytes(b"P5 4 4 255\n\x00\x00")            # truncated
    with pytest.raises(S.InvalidInputError, match="truncated"):
        S.load_ros_map(tmp_path / "map.yaml")
    (tmp_path / "map.pgm").write_bytes(b"P9 4 4 255\n")
    with pytest.raises(S.InvalidInputError):
        S.load_ros_map(tmp_path / "map.yaml")


def test_rectangles_merge_rows():
    occ = np.array([[1, 1, 0, 1], [1, 1, 0, 1], [0, 1, 1, 1]], bool)
    rects = occupancy_rectangles(occ)
    out = np.zeros_like(occ)
    for r0, r1, c0, c1 in rects:
        out[r0:r1, c0:c1] = True
    assert np.array_equal(out, occ) and len(rects) == 3          # two stacked runs and the bottom row


def test_shapely_polygons_in_a_world_model():
    shapely = pytest.importorskip("shapely")
    from shapely.geometry import MultiPolygon, Polygon
    a = Polygon([(0, 0), (2, 0), (2, 1), (0, 1)])
    b = Polygon([(5, 5), (6, 5), (5.5, 6)])
    w = S.WorldModel([S.LinearPrediction((9, 9), (0, 0), 0.5), a, MultiPolygon([b])])
    assert len(w.statics) == 2 and len(w.obstacles) == 1
    with pytest.raises(S.InvalidInputError, match="holes"):
        S.WorldModel([Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (2, 1), (2, 2)]])])
    with pytest.raises(S.InvalidInputError):
        S.polygons_from_shapely(shapely.geometry.Point(0, 0))
