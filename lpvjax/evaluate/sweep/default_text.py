"""The built-in default sweep spec (``lpvjax sweep`` without a SPEC), as TOML text."""

__all__ = ["DEFAULT_SPEC_TEXT"]

DEFAULT_SPEC_TEXT = """\
# Built-in default sweep (lpvjax sweep with no SPEC): every fault type the simulator injects on every sensor --
# biases over a range of magnitudes, slow drifts, stuck sensors, gain faults in the moving flight, a sinusoid and an
# intermittent bias -- 96 realizations per point, thresholds tuned to 1 % per flight, the GOS compared with an
# innovation (NIS) test and a CUSUM on the same flights.
[sweep]
name = "default"
description = "every fault type on every sensor: detection, delay, isolation and loss of control (built-in default)"
n = 96
seed = 0
window = 2.0
detection_target = 0.95

[thresholds]
far = 0.01
correction = "joint"
tune_n = 1000
validate_n = 1000

[scenario]
horizon = 40.0
eval_start = 10.0

[fault]
frequency = 0.5   # Hz: the sinusoid's, and the intermittent bias's on-off period
duty = 0.5        # the intermittent bias is on half of each period

[grid]
magnitude = [0.025, 0.05, 0.1, 0.25, 0.5, 1.0]  # bias: m for x, y, z; rad for psi
# the other types' magnitudes: drift m/s (rad/s), gain relative (the sensor reads (1 + m) y), stuck none
magnitude_by_type = { drift = [0.05, 0.2], stuck = [0.0], gain = [-0.5, 0.5], sinusoid = [0.1], intermittent = [0.1] }
fault_type = ["bias", "drift", "stuck", "gain", "sinusoid", "intermittent"]
onset = [20.0]
detector = ["gos", "innovation", "cusum"]   # the GOS and two textbook baselines on the same flights
"""
