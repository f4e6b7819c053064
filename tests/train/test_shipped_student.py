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
        # measured on SEEDS: 100 %, 0.46° (ppo-general, through its predictor: 12.4°)
        ("paper-flip", 1.0, 1.5),
        # measured: 100 %, 0.68° (ppo-general: 61 %, 24.4°, on evaluate's seeds)
        ("any-axis-planned-flip", 1.0, 2.5),
        # measured: 100 %, 15.3° (a recovery from upside down); ppo-general 0 %
        ("recovery-any-attitude", 14 / 16, 60.0),
        # measured: 100 %, 3.30°; ppo-general 24 %
        ("weak-rotor-hover", 14 / 16, 12.0),
    ],
)
def test_the_student_alone_flies_what_its_teacher_flies(scenario, least, rms_bound):
    success, rms = flown(scenario)
    print(f"{scenario}: success {success:.0%}, RMS {rms:.2f}°")
    assert success >= least and rms < rms_bound
