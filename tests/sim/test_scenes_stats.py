"""Scene statistics: per-scene counts of each source, summaries and the side-by-side table."""

import pytest

from activenav.sim.scenes import generate_house, generate_multiroom_house
from activenav.sim.scenes.lifull import load_lifull
from activenav.sim.scenes.stats import FIELDS, markdown_table, scene_row, summarise

# Two rooms side by side joined by a door, labelled bedroom and balcony (a balcony is no room).
TWO_ROOMS = [
    "0\t0\t200\t0\twall\t1\t1", "0\t100\t200\t100\twall\t1\t1", "0\t0\t0\t100\twall\t1\t1",
    "200\t0\t200\t100\twall\t1\t1", "100\t0\t100\t100\twall\t1\t1", "101\t40\t101\t89\tdoor\t1\t2",
    "10\t5\t30\t25\ttoilet\t1\t1", "40\t40\t60\t60\tbedroom\t1\t1", "140\t40\t160\t60\tbalcony\t1\t1",
]


def test_house_row_counts_its_meta_and_draws_an_episode():
    scene = generate_multiroom_house(800_007)
    row = scene_row(scene, 0)
    m = scene.meta
    assert (row["footprint_m2"], row["rooms"], row["doors"], row["furniture"]) == (
        m["area_m2"], m["rooms"], m["doors"] + m["openings"], len(m["furniture"]))
    assert 0.45 * m["area_m2"] < row["navigable_m2"] < m["area_m2"]
    assert len(row["legs_m"]) == 3 and all(2.0 <= leg <= 20.0 for leg in row["legs_m"])
    assert scene_row(scene, 0) == row  # the episode is seeded by its index


def test_lifull_row_counts_rooms_doors_fixtures(tmp_path):
    path = tmp_path / "plan.txt"
    path.write_text("\n".join(TWO_ROOMS) + "\n")
    row = scene_row(load_lifull(path), 0)
    assert (row["rooms"], row["doors"], row["furniture"]) == (1, 1, 1)
    assert "footprint_m2" not in row
    assert len(row["legs_m"]) == 3 and min(row["legs_m"]) >= 2.0  # back and forth through the door
    path.write_text("\n".join(TWO_ROOMS[:4] + ["0\t0\t0\t100\twall\t1\t1"]).replace("200", "100") + "\n")
    assert scene_row(load_lifull(path), 0)["legs_m"] is None  # one 1.6 m room: no 2 m leg


def test_summary_and_table():
    rows = [scene_row(generate_house(n), n) for n in range(3)]
    rows.append({"scene_id": "x", "navigable_m2": 1.0, "legs_m": None})
    s = summarise(rows)
    assert (s["scenes"], s["no_episode"], s["navigable_m2"]["n"], s["rooms"]["n"], s["leg_m"]["n"]) == (4, 1, 4, 3, 9)
    assert s["episode_m"]["mean"] == pytest.approx(sum(sum(r["legs_m"]) for r in rows[:3]) / 3)
    assert s["navigable_m2"]["p5"] <= s["navigable_m2"]["p50"] <= s["navigable_m2"]["p95"]
    table = markdown_table({"a": s, "b": summarise(rows[:1])})
    assert len(table.splitlines()) == 3 + len(FIELDS)
    assert "| scenes (without a 3-ON episode) | 4 (1) | 1 (0) |" in table
