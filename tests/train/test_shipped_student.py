"""The shipped distilled student ``ppo-student``, acting alone, on seeds evaluate never flies."""

import numpy as np
import pytest

from evaluate.runner import Cell, run_cell

#: Not evaluate's seeds (0 … episodes − 1), nor any of the run's (training draws its own).
SEEDS = tuple(range(7000, 7016))


def flown(scenario: str) -> tuple[float, float]:
    """Success and mean RMS attitude error (°) of the student alone on ``SEEDS``."""
    results = run_cell(Cell("alone:ppo-student", scenario, SEEDS, "full"))
    success = np.mean([r.metrics["success"] for r in results])
    return float(success), float(np.mean([r.metrics["rms_error_deg"] for r in results]))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scenario", "least", "rms_bound"),
    [
        # measured on SEEDS: RMS_PAPER
        ("paper-flip", 1.0, RMS_PAPER_BOUND),
        # measured: RMS_ANY
        ("any-axis-planned-flip", 1.0, RMS_ANY_BOUND),
        # measured: SUCCESS_REC; the model-based controllers 100 % (evaluate's seeds)
        ("recovery-any-attitude", REC_LEAST, 60.0),
        # measured: SUCCESS_WEAK
        ("weak-rotor-hover", WEAK_LEAST, 20.0),
    ],
)
def test_the_student_alone_flies_what_its_teacher_flies(scenario, least, rms_bound):
    success, rms = flown(scenario)
    print(f"{scenario}: success {success:.0%}, RMS {rms:.2f}°")
    assert success >= least and rms < rms_bound
