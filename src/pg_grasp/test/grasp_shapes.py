"""Small test objects (object frame, metres, resting on z = 0) with known grasp properties."""

import numpy as np
import trimesh


def cube(side: float = 0.05) -> trimesh.Trimesh:
    """A cube on the floor: its bottom is on the floor, so no contact can hold it from below."""
    box = trimesh.creation.box((side, side, side))
    box.apply_translation([0.0, 0.0, side / 2])
    return box


def t_shape() -> trimesh.Trimesh:
    """A T standing on its stem (8 × 3 cm bar, 1.5 cm thick, on a 2 cm wide, 4.5 cm high stem): the bar's
    underside is an overhang that contacts can lift."""
    bar = trimesh.creation.box((0.08, 0.03, 0.015))
    bar.apply_translation([0.0, 0.0, 0.0525])
    stem = trimesh.creation.box((0.02, 0.03, 0.045))
    stem.apply_translation([0.0, 0.0, 0.0225])
    mesh = trimesh.boolean.union([bar, stem], engine="manifold")
    assert mesh.is_watertight
    return mesh


def gravity() -> np.ndarray:
    return np.array([0.0, 0.0, -1.0])


def table(underside: float) -> trimesh.Trimesh:
    """The T's 8 x 3 cm bar, 1.5 cm thick, on its 2 cm wide stem, with the bar's underside ``underside`` (m)
    above the floor: below about 12.5 mm the slot under the bar is too low for a finger (see
    test_finger_model)."""
    bar = trimesh.creation.box(bounds=[(-0.04, -0.015, underside), (0.04, 0.015, underside + 0.015)])
    stem = trimesh.creation.box(bounds=[(-0.01, -0.015, 0.0), (0.01, 0.015, underside + 0.001)])
    mesh = trimesh.boolean.union([bar, stem], engine="manifold")
    assert mesh.is_watertight
    return mesh
