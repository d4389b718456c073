"""Fixtures: synthetic results folders (see synthetic_results.py; fabricated, not results)."""

from __future__ import annotations

from pathlib import Path

import pytest
from synthetic_results import (
    AUTONOMOUS,
    CHATTERING,
    PAPER_SUCCESSES,
    SHARED,
    write_synthetic_folder,
)


@pytest.fixture(scope="session")
def paper_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_folder(
        tmp_path_factory.mktemp("paper"),
        PAPER_SUCCESSES,
        {"autonomous": AUTONOMOUS, "shared": SHARED},
    )


@pytest.fixture(scope="session")
def paper_report(paper_folder: Path):
    from pegexp.report import build_report

    return build_report(paper_folder)


@pytest.fixture(scope="session")
def chattering_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_folder(
        tmp_path_factory.mktemp("chattering"),
        {"unfiltered": (1, 1), "filtered": (1, 1), "switched": (1, 1)},
        CHATTERING,
        offsets_mm=(0.0, 30.0),
        runs=1,
        duration_s=14.0,
        name="chattering",
    )
