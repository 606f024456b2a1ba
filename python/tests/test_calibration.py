"""Calibration.command on arrays against the reference's result.txt, bit for bit."""
import numpy as np
import pytest

from conftest import RELEASE_DIR, TEST_DATA, read_calibration_inputs, read_columns

EXPECTED = TEST_DATA / "calibration" / "expected"


def result_lines(heading, distance):
    # The reference packager: distance through its %.9f CSV form, heading through %.6f, then "%.6f %.6f".
    return ["%.6f %.6f" % (float("%.6f" % h), float("%.9f" % d)) for h, d in zip(heading, distance)]


@pytest.mark.parametrize("threads", [1, 2, 0])
def test_fixture_gives_result_txt_bit_for_bit(rasr, threads):
    candidates, phi, image_a, image_b = read_calibration_inputs()
    cal = rasr.Calibration.release()
    heading, distance = cal.command(candidates, phi, self_pair=rasr.self_pairs(image_a, image_b), threads=threads)
    assert heading.dtype == np.float64 and distance.dtype == np.float64 and heading.shape == (len(phi),)
    expected = (EXPECTED / "result.txt").read_text().splitlines()
    got = result_lines(heading, distance)
    assert len(got) == len(expected) == 20118
    mismatches = [i for i, (g, e) in enumerate(zip(got, expected)) if g != e]
    assert not mismatches, f"{len(mismatches)} rows differ, first {mismatches[0]}: {got[mismatches[0]]!r} vs {expected[mismatches[0]]!r}"
    # The reference's columns (distance_col.csv %.9f, heading_col.csv %.6f) hold every row's
    # command before the self-pair rule.
    raw_heading, raw_distance = cal.command(candidates, phi, threads=threads)
    keep = ~rasr.self_pairs(image_a, image_b)
    assert np.array_equal(raw_heading[keep], heading[keep]) and np.array_equal(raw_distance[keep], distance[keep])
    assert ["%.9f" % d for d in raw_distance] == read_columns(EXPECTED / "distance_col.csv", "range_pred")[0]
    assert ["%.6f" % h for h in raw_heading] == read_columns(EXPECTED / "heading_col.csv", "heading_pred")[0]


def test_explicit_files_and_one_pair(rasr):
    cal = rasr.Calibration.load(RELEASE_DIR / "lastmeter_config.json", RELEASE_DIR / "heading_transform.json")
    assert cal.heads == 4 and len(cal.boundaries) == 6
    h, d = cal.command_one([93.29, 92.86, 93.69, 93.00], 172.05)
    assert (h, d) == (-180.0, 92.5)  # the README's library example
    hh, dd = cal.command(np.array([[93.29, 92.86, 93.69, 93.00]]), np.array([172.05]))
    assert (hh[0], dd[0]) == (h, d)


def test_self_pair_rule_names(rasr):
    got = rasr.self_pairs(["s/a.jpg", "s/a.jpg", " x\\b.png "], ["t/a.jpg", "s/c.jpg", "b.png"])
    assert got.dtype == np.bool_ and got.tolist() == [True, False, True]


def test_lists_are_converted(rasr):
    cal = rasr.Calibration.release()
    h, d = cal.command([[93.29, 92.86, 93.69, 93.00]], [172.05])
    assert (h[0], d[0]) == (-180.0, 92.5)
