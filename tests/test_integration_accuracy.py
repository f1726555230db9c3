"""The closed-loop integrator converges at fourth order when the step is halved (smooth effects)."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_accuracy import smooth_machine, step_halving  # noqa: E402


def test_step_halving_order_and_size(machine):
    rows = step_halving(smooth_machine(machine), 2.0, [1, 2, 4])
    (_, change_1ms, order), (_, change_half, _) = rows
    assert change_1ms < 10e-9, f"halving the 1 ms step changed the strut lengths by {change_1ms:.3g} m"
    assert order >= 3.5, f"observed order {order:.2f} (changes {change_1ms:.3g}, {change_half:.3g} m)"
    assert np.isfinite(change_half) and change_half > 0
