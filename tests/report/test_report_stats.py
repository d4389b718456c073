import math

import pandas as pd
import pytest

from pegexp.report.stats import error_tolerance, summarize, time_stats, wilson_interval


@pytest.mark.parametrize(
    ("successes", "n", "low", "high"),
    [
        (7, 10, 0.3968, 0.8922),  # worked by hand: centre 0.6446, half-width 0.2477
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (1, 1, 0.2065, 1.0),
    ],
)
def test_wilson_interval_matches_hand_worked_values(successes, n, low, high):
    got_low, got_high = wilson_interval(successes, n)
    assert got_low == pytest.approx(low, abs=5e-4)
    assert got_high == pytest.approx(high, abs=5e-4)


def test_wilson_interval_of_no_trials_is_nan():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


@pytest.mark.parametrize(("successes", "n"), [(-1, 3), (4, 3)])
def test_wilson_interval_rejects_impossible_counts(successes, n):
    with pytest.raises(ValueError):
        wilson_interval(successes, n)


@pytest.mark.parametrize(
    ("offsets", "rates", "kind", "offset", "text"),
    [
        ((0, 5, 10, 15), (1.0, 0.9, 0.3, 0.0), "at", 5 + 5 * 0.4 / 0.6, "8.3"),
        ((0, 10, 20, 30), (1.0, 1.0, 0.6, 0.5), "at_least", 30, "≥ 30"),
        ((5, 10), (0.4, 0.0), "below", 5, "< 5"),
        ((0, 5, 10), (1.0, 0.5, 0.0), "at", 5.0, "5"),  # exactly 0.5 is not below
        ((10, 0, 5), (0.0, 1.0, 1.0), "at", 7.5, "7.5"),  # unsorted input
        ((0, 5, 10, 15), (1.0, 0.0, 1.0, 1.0), "at", 2.5, "2.5"),  # first crossing counts
        ((0,), (1.0,), "at_least", 0, "≥ 0"),
    ],
)
def test_error_tolerance(offsets, rates, kind, offset, text):
    tolerance = error_tolerance(offsets, rates)
    assert tolerance.kind == kind
    assert tolerance.offset_mm == pytest.approx(offset)
    assert tolerance.text == text


def test_time_stats_uses_sample_std_and_needs_two_values():
    assert time_stats([4.0, 6.0]) == (5.0, pytest.approx(math.sqrt(2)))
    mean, std = time_stats([4.0, math.nan])
    assert mean == 4.0 and math.isnan(std)
    assert all(math.isnan(v) for v in time_stats([]))


def test_summarize_orders_conditions_and_offsets_and_times_only_successes():
    trials = pd.DataFrame(
        {
            "condition": ["b", "b", "a", "a", "a"],
            "offset_x_mm": [10.0, 0.0, 0.0, 0.0, 0.0],
            "success": [True, False, True, True, False],
            "completion_time_s": [5.0, math.nan, 4.0, 6.0, 99.0],
        }
    )
    summary = summarize(trials, ["a", "b"])
    assert list(zip(summary["condition"], summary["offset_x_mm"], strict=True)) == [
        ("a", 0.0),
        ("b", 0.0),
        ("b", 10.0),
    ]
    a = summary.iloc[0]
    assert (a["n"], a["successes"], a["success_rate"]) == (3, 2, pytest.approx(2 / 3))
    assert a["time_mean_s"] == 5.0  # the failed trial's 99 s does not count
    assert (a["ci_low"], a["ci_high"]) == pytest.approx(wilson_interval(2, 3))
    assert math.isnan(summary.iloc[2]["time_std_s"])
