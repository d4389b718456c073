"""Who a trial's person is: the station's label, a drawn subject, or the protocol's one."""

from __future__ import annotations

import pandas as pd

from pegexp.twin.recording import _subject_keys
from pegexp.twin.result import twin_label


def test_the_station_label_wins_then_the_subject_number_then_nobody():
    rows = pd.DataFrame({"subject": [0, 0, 1, 2], "subject_label": ["P01", None, None, ""]})
    assert list(_subject_keys(rows)) == ["P01", "", "subject 1", "subject 2"]
    assert list(_subject_keys(pd.DataFrame({"subject": [0, 3]}))) == ["", "subject 3"]


def test_a_label_becomes_a_protocol_name_part():
    assert twin_label("subject 1") == "subject-1"
    assert twin_label("P 01/ä") == "P-01"
    assert twin_label("///") == "person"
