"""The generated test families (bench/families): the manifest reads as the bench reads it, every part is the
closed solid its entry describes (slot heights, hole diameters, low holds, ring windows, debris shells), the
generator repeats its files byte for byte, and ``./pg bench --manifest`` runs that set with a per-family
summary. Frames: the stored object frame (metres, Z up, floor z = 0, box centred on x = y = 0)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from pg_bringup import bench_cli

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "bench" / "objects"))

import evaluation_set as es  # noqa: E402  (lives in bench/objects, put on the path above)
import families  # noqa: E402  (bench/families.py)

MANIFEST_PATH = families.OUT / "manifest.json"
DOC = es.load_manifest(MANIFEST_PATH)
ENTRIES = DOC["objects"]
FILES = sorted({e["file"] for e in ENTRIES})
BY_FILE = {e["file"]: e for e in ENTRIES}
AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def shells(file: str) -> list[trimesh.Trimesh]:
    """The closed shells of a stored file, the largest (the part) first."""
    mesh = trimesh.load(families.OUT / file, file_type="stl", process=True)
    return sorted(mesh.split(only_watertight=False), key=lambda body: -abs(body.volume))


def part(file: str) -> trimesh.Trimesh:
    return shells(file)[0]


def hit_distance(mesh: trimesh.Trimesh, origin, direction) -> float | None:
    """Distance (m) along a unit ``direction`` from ``origin`` to the first surface, None if it hits none."""
    origin, direction = np.asarray([origin], float), np.asarray([direction], float)
    locations, _, _ = mesh.ray.intersects_location(origin, direction)
    if len(locations) == 0:
        return None
    return float(np.min((locations - origin) @ direction[0]))


def entries_of(family: str) -> list[dict]:
    return [e for e in ENTRIES if e["family"] == family]


# --- the manifest ---------------------------------------------------------------------------------------


def test_manifest_has_the_evaluation_set_fields_and_a_family_each():
    names = [e["name"] for e in ENTRIES]
    assert len(names) == len(set(names)) and 20 <= len(names) <= 30
    for e in ENTRIES:
        assert not [k for k in es.REQUIRED if k not in e], e["name"]
        assert e["category"] in es.CATEGORIES and e["grasp"] in es.GRASPS
        assert e["family"] in families.FAMILIES and isinstance(e["held_out"], bool)
        assert Path(e["path"]).is_file()
        es.placement_rotation(e["placement"])  # raises on a malformed placement
        es.entry_params(e)  # raises on an unknown or out-of-range override
    for family in families.FAMILIES:
        held = [e["held_out"] for e in entries_of(family)]
        assert any(held) and not all(held), f"{family}: needs parts both tuned on and held out"


def test_rings_are_grasped_from_above_and_side_keyholes_turned():
    assert all(e["grasp"] == "down" for e in entries_of("ring_from_above"))
    side = [e for e in entries_of("keyhole") if e["name"].endswith("_side")]
    assert side and all(e["placement"] == {"rpy": [0.0, 0.0, math.pi / 2]} for e in side)


def test_the_flange_axis_height_is_the_robots():
    assert DOC["flange_axis_z_m"] == pytest.approx(families.flange_axis_height(), abs=1e-6)


def test_the_generator_repeats_every_file_and_the_manifest(tmp_path):
    fresh = families.generate(tmp_path)
    for file in FILES:
        assert (tmp_path / file).read_bytes() == (families.OUT / file).read_bytes(), f"{file} is stale: rerun"
    stored = json.loads(MANIFEST_PATH.read_text())
    assert fresh == stored, "bench/families/manifest.json is stale: rerun python bench/families.py"


def test_every_entry_places_as_the_bench_places_it():
    for e in ENTRIES:
        if e["family"] == "debris":  # the part alone: what its shells do to loading is the pipeline's business
            params = es.entry_params(e)
            scene = es.place(part(e["file"]), e["placement"], params, down=e["grasp"] == "down")
        else:
            _, scene, _ = es.entry_setup(e)
        assert scene.mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-6), e["name"]


# --- every file -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("file", FILES)
def test_part_is_one_closed_body_with_the_stated_facts(file):
    e = BY_FILE[file]
    bodies = shells(file)
    body = bodies[0]
    assert len(bodies) == e["shells"] == (1 if e["family"] != "debris" else len(e["dimensions"]["shells"]) + 1)
    assert body.is_watertight and body.is_winding_consistent and body.volume > 0
    assert (families.OUT / file).stat().st_size < 300_000
    assert np.allclose(body.extents, e["extent_m"], atol=1e-4)
    assert body.volume == pytest.approx(e["volume_m3"], rel=1e-3)
    assert (2 - body.euler_number) // 2 == e["genus"]
    lo, hi = body.bounds
    assert lo[2] == pytest.approx(0.0, abs=1e-6) and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-6)


@pytest.mark.parametrize("file", sorted({e["file"] for e in entries_of("debris")}))
def test_debris_shells_are_tiny_and_inside_the_part(file):
    body, *debris = shells(file)
    stated = BY_FILE[file]["dimensions"]["shells"]
    assert len(debris) == len(stated) >= 2
    for shell in debris:
        assert abs(shell.volume) < 1.1e-9  # at most the 1 mm cube
        assert body.contains(shell.vertices).all()
    inverted = [shell.volume < 0 for shell in sorted(debris, key=lambda s: tuple(np.round(s.centroid, 4)))]
    expected = [s["inverted"] for s in sorted(stated, key=lambda s: tuple(np.round(s["centre_m"], 4)))]
    assert inverted == expected


# --- the swept dimensions -------------------------------------------------------------------------------


@pytest.mark.parametrize("entry", entries_of("keyhole"), ids=lambda e: e["name"])
def test_keyhole_slot_has_its_floor_ceiling_depth_and_leg(entry):
    d = entry["dimensions"]
    turn = es.placement_rotation(entry["placement"])[:3, :3]
    mesh = part(entry["file"]).apply_transform(es.placement_rotation(entry["placement"]))
    front = -d["block_m"][1] / 2
    mid_z = d["slot_floor_z_m"] + d["slot_height_m"] / 2
    # Into the slot from in front of its opening (turned as the entry turns the part): it ends at its depth.
    opening = turn @ [0.0, -1.0, 0.0]
    assert np.allclose(opening, [1.0, 0.0, 0.0] if entry["name"].endswith("_side") else [0.0, -1.0, 0.0])
    start = np.array([0.0, front - 0.05, mid_z])
    assert hit_distance(mesh, turn @ start, turn @ [0.0, 1.0, 0.0]) == pytest.approx(0.05 + d["slot_depth_m"], abs=1e-6)
    inside = turn @ [0.0, front + 0.01, mid_z]
    assert hit_distance(mesh, inside, [0.0, 0.0, -1.0]) == pytest.approx(d["slot_height_m"] / 2, abs=1e-6)
    assert hit_distance(mesh, inside, [0.0, 0.0, 1.0]) == pytest.approx(d["slot_height_m"] / 2, abs=1e-6)
    assert d["slot_floor_z_m"] - DOC["flange_axis_z_m"] == pytest.approx(d["slot_floor_above_flange_axis_m"], abs=1e-4)
    assert d["slot_floor_z_m"] + d["slot_height_m"] + 0.01 <= d["block_m"][2]
    in_leg = turn @ [0.0, front + d["slot_depth_m"] - 0.005, mid_z]
    top = d["leg_top_z_m"] if d["leg"] else d["slot_floor_z_m"] + d["slot_height_m"]
    assert in_leg[2] + hit_distance(mesh, in_leg, [0.0, 0.0, 1.0]) == pytest.approx(top, abs=1e-6)


HOLED = [e for e in ENTRIES if "holes" in e["dimensions"]]


@pytest.mark.parametrize("entry", HOLED, ids=lambda e: e["name"])
def test_holes_go_through_at_their_diameter(entry):
    mesh = part(entry["file"])
    for h in entry["dimensions"]["holes"]:
        axis = AXES[h["axis"]]
        across = [AXES[a] for a in "xyz" if a != h["axis"]]
        radius = h["diameter_m"] / 2
        inscribed = radius * math.cos(math.pi / h["segments"])
        start = np.asarray(h["centre_m"]) - 0.2 * axis
        for u in across:
            for sign in (-1.0, 1.0):
                # Inside the hole's polygon a line runs through untouched; just outside its corners it meets solid.
                assert hit_distance(mesh, start + sign * 0.9 * inscribed * u, axis) is None, (entry["name"], h)
                assert hit_distance(mesh, start + sign * 1.05 * radius * u, axis) is not None, (entry["name"], h)


@pytest.mark.parametrize("entry", entries_of("low_holds"), ids=lambda e: e["name"])
def test_low_parts_are_held_only_near_the_floor(entry):
    mesh = part(entry["file"])
    d = entry["dimensions"]
    normals_z, tops = mesh.face_normals[:, 2], mesh.vertices[mesh.faces][:, :, 2].max(axis=1)
    holds = (normals_z < -0.1) & (tops > 1e-6)  # down-facing and not resting on the floor
    assert holds.any()
    assert tops[holds].max() == pytest.approx(d["hold_top_z_m"], abs=1e-5)
    if "thickness_m" in d:
        assert mesh.extents[2] == pytest.approx(d["thickness_m"], abs=1e-6)
        # 1 mm in from the top's edge the plate is undercut: a line up from the floor meets it 1 mm up (45°).
        edge = d["top_m"][0] / 2 - 0.001
        assert hit_distance(mesh, [edge, 0.0, -0.01], [0.0, 0.0, 1.0]) == pytest.approx(
            0.01 + d["thickness_m"] - 0.001, abs=1e-5
        )
    else:
        overhang = (d["block_m"][0] + d["pedestal_m"][0]) / 4
        assert hit_distance(mesh, [overhang, 0.0, -0.01], [0.0, 0.0, 1.0]) == pytest.approx(0.01 + d["hold_z_m"])


@pytest.mark.parametrize("entry", entries_of("ring_from_above"), ids=lambda e: e["name"])
def test_rings_are_open_from_above_with_their_windows(entry):
    mesh = part(entry["file"])
    d = entry["dimensions"]
    assert hit_distance(mesh, [0.0, 0.0, 0.2], [0.0, 0.0, -1.0]) is None  # a ring: nothing on its axis
    assert mesh.extents[2] == pytest.approx(d["height_m"], abs=1e-6)
    middle = d["window_bottom_z_m"] + d["window_size_m"][1] / 2
    for angle in d["window_angles_deg"]:
        out = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle)), 0.0])
        assert hit_distance(mesh, [0.0, 0.0, middle], out) is None, angle  # out through the window
        assert hit_distance(mesh, [0.0, 0.0, d["window_bottom_z_m"] - 0.005], out) is not None, angle
    if d["split_m"]:
        assert hit_distance(mesh, [0.0, 0.0, 0.001], [1.0, 0.0, 0.0]) is None  # the slit runs the full height


# --- ./pg bench --manifest ------------------------------------------------------------------------------


def pg_bench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pg_bringup.cli", "bench", *args], capture_output=True, text=True, timeout=60
    )


def test_bench_manifest_option_selects_the_families():
    done = pg_bench("--manifest", str(MANIFEST_PATH), "--list")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [e["name"] for e in ENTRIES]
    assert bench_cli.parse([]).manifest == es.MANIFEST.resolve()  # the evaluation set stays the default
    assert pg_bench("--manifest", str(MANIFEST_PATH.with_name("none.json")), "--list").returncode == 2


def test_bench_table_counts_verified_parts_per_family(tmp_path):
    rows = [
        {"object": "a", "family": "keyhole", "held_out": False, "success": True, "total_s": 10.0},
        {"object": "b", "family": "keyhole", "held_out": True, "success": False, "error": "NO_TRAJECTORY: x"},
        {"object": "c", "family": "debris", "held_out": True, "success": True, "total_s": 20.0},
    ]
    text = bench_cli.write_tables(rows, tmp_path)
    assert "| keyhole | 1/2 | 0/1 |" in text and "| debris | 1/1 | 1/1 |" in text
    header = text.splitlines()[0]
    assert header.startswith("| object | family | held_out |")
    assert json.loads((tmp_path / "bench.json").read_text())["families"][0]["verified"] == 1
    plain = bench_cli.write_tables([{"object": "a", "success": True}], tmp_path)
    assert "| family |" not in plain and "held_out" not in plain


def test_bench_records_a_refused_part_without_starting_a_graph(tmp_path):
    missing = {**ENTRIES[0], "name": "missing", "path": str(tmp_path / "missing.stl")}
    args = bench_cli.parse(["--manifest", str(MANIFEST_PATH), "--out", str(tmp_path)])
    row = bench_cli.run_one(missing, args)
    assert row["success"] is False and row["family"] == ENTRIES[0]["family"]
    assert row["error"].split(":")[0].isupper() and "missing.stl" in row["error"]
