import numpy as np

from arlight.core.timing import StepTimer


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_steps_are_accumulated_in_first_seen_order():
    clock = FakeClock()
    timer = StepTimer(clock)
    for duration in (0.010, 0.030, 0.020):
        with timer.step("splat"):
            clock.now += duration
        with timer.step("fit"):
            clock.now += 0.001
    assert timer.steps == ["splat", "fit"]
    np.testing.assert_allclose(timer.samples_ms("splat"), [10, 30, 20])
    np.testing.assert_allclose(timer.medians_ms()["splat"], 20.0)
    table = timer.table("t")
    assert table.row_count == 3  # two steps and the total


def test_a_failing_step_is_still_counted():
    clock = FakeClock()
    timer = StepTimer(clock)
    try:
        with timer.step("boom"):
            clock.now += 0.5
            raise RuntimeError
    except RuntimeError:
        pass
    np.testing.assert_allclose(timer.samples_ms("boom"), [500.0])
