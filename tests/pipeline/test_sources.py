

def test_accelerometers_away_from_the_cg_are_moved_to_it(tmp_path):
    """The paper's drive measured 0.8 m ahead of and 0.3 m right of the CG: with [imu] the estimate is the CG log's."""
    import numpy as np
    import pandas as pd

    from vestim.layout import LOG_OPTIONAL, LOG_REQUIRED
    from vestim.physics.params import default_vehicle_text, load_vehicle_file
    from vestim.pipeline.log_estimate import estimate
    from vestim.pipeline.sources import load_log
    from vestim.simulation.loop import run_scenario
    from vestim.simulation.scenarios import SCENARIOS

    columns = run_scenario(SCENARIOS["paper"], dt=1e-4).columns
    frame = pd.DataFrame({name: columns[name] for name in LOG_REQUIRED + LOG_OPTIONAL})
    x, y = 0.8, -0.3
    r = frame["yaw_rate"].to_numpy()
    r_dot = np.gradient(r, frame["t"].to_numpy())
    measured = frame.assign(ax=frame["ax"] - r_dot * y - r**2 * x, ay=frame["ay"] + r_dot * x - r**2 * y)  # a_p = a_cg + r_dot z x p - r^2 p
    frame.to_csv(tmp_path / "cg.csv", index=False)
    measured.to_csv(tmp_path / "imu.csv", index=False)
    (tmp_path / "car.toml").write_text(default_vehicle_text())
    (tmp_path / "imu.toml").write_text(default_vehicle_text() + f"\n[imu]\nx = {x}\ny = {y}\n")
    plain, mounted = load_vehicle_file(tmp_path / "car.toml"), load_vehicle_file(tmp_path / "imu.toml")

    def vy_rmse(log_name, vehicle_file):
        log = load_log(tmp_path / log_name, None, vehicle_file.vehicle, vehicle_file.imu)
        return estimate(log, vehicle_file.vehicle, vehicle_file.gains).metrics["rmse"]["vy"], log

    at_cg, _ = vy_rmse("cg.csv", plain)
    ignored, _ = vy_rmse("imu.csv", plain)
    moved, log = vy_rmse("imu.csv", mounted)
    assert np.abs(log.columns["ax"] - frame["ax"].to_numpy())[50:-50].max() < 0.02  # back at the CG, to the yaw acceleration's fit
    assert moved < at_cg + 2e-3 and ignored > 5 * moved
