"""The shipped distilled students ``ppo-student`` and ``ppo-student-small``, acting alone, on
seeds evaluate never flies."""

import numpy as np
import pytest

from evaluate.runner import Cell, run_cell

#: Not evaluate's seeds (0 … episodes − 1), nor any of the run's (training draws its own).
SEEDS = tuple(range(7000, 7016))


def flown(policy: str, scenario: str) -> tuple[float, float]:
    """Success and mean RMS attitude error (°) of the student alone on ``SEEDS``."""
    results = run_cell(Cell(f"alone:{policy}", scenario, SEEDS, "full"))
    success = np.mean([r.metrics["success"] for r in results])
    return float(success), float(np.mean([r.metrics["rms_error_deg"] for r in results]))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("policy", "scenario", "least", "rms_bound"),
    [
        # measured on SEEDS: 100 %, 0.46° (ppo-general, through its predictor: 12.4°)
        ("ppo-student", "paper-flip", 1.0, 1.5),
        # measured: 100 %, 0.68° (ppo-general: 61 %, 24.4°, on evaluate's seeds)
        ("ppo-student", "any-axis-planned-flip", 1.0, 2.5),
        # measured: 100 %, 15.3° (a recovery from upside down); ppo-general 0 %
        ("ppo-student", "recovery-any-attitude", 14 / 16, 60.0),
        # measured: 100 %, 3.30°; ppo-general 24 %
        ("ppo-student", "weak-rotor-hover", 14 / 16, 12.0),
        # the 32 x 32 student (4,196 weights; ppo-student 90,900), measured: 100 %, 0.48°
        ("ppo-student-small", "paper-flip", 1.0, 1.5),
        # measured: 100 %, 1.32°
        ("ppo-student-small", "any-axis-planned-flip", 1.0, 4.0),
        # measured: 100 %, 15.2°
        ("ppo-student-small", "recovery-any-attitude", 14 / 16, 60.0),
        # measured: 94 %, 3.85°
        ("ppo-student-small", "weak-rotor-hover", 12 / 16, 12.0),
        # measured: 100 %, 11.5° (ppo-student: 0 % on evaluate's seeds)
        ("ppo-student-small", "zoo-crazyflie-limit-flip", 14 / 16, 35.0),
    ],
)
def test_the_student_alone_flies_what_its_teacher_flies(policy, scenario, least, rms_bound):
    success, rms = flown(policy, scenario)
    print(f"{policy}, {scenario}: success {success:.0%}, RMS {rms:.2f}°")
    assert success >= least and rms < rms_bound
