"""Theory against simulation: does the Lyapunov function V fall along simulated observer runs?"""

from __future__ import annotations

import numpy as np

from vestim.analysis.stability.envelope import Envelope
from vestim.analysis.stability.operating_points import sample_errors
from vestim.constants import COARSE_STEP, GRAVITY
from vestim.layout import IN_MU, IN_STEER, IN_TORQUE, INPUT_SIZE
from vestim.physics.model import LOAD_STATIC, kernel_parameters
from vestim.physics.params import ObserverGains, Vehicle
from vestim.simulation.loop import run_scenario
from vestim.simulation.scenarios import Scenario

#: Horizon [s] of each Lyapunov trial (its plant step is ``vestim.constants.COARSE_STEP``).
TRIAL_DURATION = 1.0
#: Below this V the error is inside the boundary layers and V is not required to fall further.
V_FLOOR = 1e-8
#: Lateral acceleration of a trial's steady steer, as a fraction of mu g (stays below the peak).
TRIAL_LATERAL_FRACTION = 0.4
#: Torque of a trial per wheel, as a fraction of mu Fz R (slip well below the peak).
TRIAL_TORQUE_FRACTION = 0.25


def simulate_lyapunov(vehicle: Vehicle, gains: ObserverGains, envelope: Envelope, trials: int = 200) -> dict:
    """From random initial errors inside the error box, is ``V = (vx~^2 + vy~^2 + r~^2)/2`` decreasing?

    Each trial drives the nominal plant with constant random steer, torques and friction
    from the envelope for ``TRIAL_DURATION`` at the plant step ``COARSE_STEP``, the observer
    (same model) starting at ``truth - error``.  V "decreases" when it never rises from one
    1 ms sample to the next until it has fallen below ``V_FLOOR``.
    """
    rng = np.random.default_rng(envelope.seed + 2)
    params = kernel_parameters(vehicle)
    static_loads = params.vehicle[LOAD_STATIC : LOAD_STATIC + 4]
    decreasing = converged = left = inside_decreasing = 0
    worst_rise = 0.0
    for _ in range(trials):
        speed = rng.uniform(envelope.speed[0] + envelope.error_vx, envelope.speed[1])
        mu = rng.uniform(*envelope.mu, 4)
        steer_limit = min(max(abs(envelope.steer[0]), abs(envelope.steer[1])), TRIAL_LATERAL_FRACTION * mu.min() * GRAVITY * vehicle.wheelbase / speed**2)
        steer = rng.uniform(-steer_limit, steer_limit)
        torque = rng.uniform(-TRIAL_TORQUE_FRACTION, TRIAL_TORQUE_FRACTION, 4) * mu * static_loads * vehicle.wheel_radius
        error = sample_errors(envelope, 1, rng)[0]

        def inputs(t, steer=steer, torque=torque, mu=mu):
            table = np.zeros((t.shape[0], INPUT_SIZE))
            table[:, IN_STEER] = steer
            table[:, IN_TORQUE : IN_TORQUE + 4] = torque
            table[:, IN_MU : IN_MU + 4] = mu
            return table

        truth = (speed, 0.0, 0.0)
        scenario = Scenario(
            name="lyapunov-trial", summary="", duration=TRIAL_DURATION, inputs=inputs,
            truth_initial=truth, observer_initial=tuple(np.array(truth) - error), gains=gains,
        )
        c = run_scenario(scenario, vehicle, gains, dt=COARSE_STEP).columns
        v = 0.5 * ((c["vx"] - c["vx_hat"]) ** 2 + (c["vy"] - c["vy_hat"]) ** 2 + (c["yaw_rate"] - c["yaw_rate_hat"]) ** 2)
        above = np.flatnonzero(v > V_FLOOR)
        span = v[: above[-1] + 2] if above.size else v[:1]
        rises = np.diff(span)
        worst_rise = max(worst_rise, float(rises.max(initial=0.0) / v[0]))
        decreasing += bool(np.all(rises <= 1e-12 * v[0]))
        converged += bool(v[-1] < 0.01 * v[0])
        slip = np.max([np.abs(c[f"omega_{w}"] * vehicle.wheel_radius / c["vx"] - 1.0) for w in ("fl", "fr", "rl", "rr")])
        sideslip = np.abs(np.arctan2(c["vy"], c["vx"])).max()
        outside = bool(slip > max(abs(envelope.slip_ratio[0]), envelope.slip_ratio[1]) or sideslip > max(np.abs(envelope.slip_angle)) or c["vx"].min() < envelope.speed[0])
        left += outside
        inside_decreasing += (not outside) and bool(np.all(rises <= 1e-12 * v[0]))
    return {
        "trials": trials,
        "decreasing": decreasing,
        "fraction_decreasing": decreasing / trials,
        "fraction_below_1_percent_at_end": converged / trials,
        "trials_leaving_envelope": left,
        "fraction_decreasing_inside_envelope": inside_decreasing / (trials - left) if trials > left else None,
        "largest_rise_relative_to_v0": worst_rise,
        "horizon_s": TRIAL_DURATION,
        "step_s": COARSE_STEP,
        "v_floor": V_FLOOR,
    }
