"""State estimation: what the plant's sensors (or its ground truth) say, turned into the
`VehicleState` the controllers fly on.

- `samples`: typed, SI, NED/FRD samples decoded from HIL_SENSOR, HIL_GPS and HIL_STATE_QUATERNION.
- `interface`: the `Estimator` protocol the vehicle shell talks to, and `EstimatorHealth`.
- `truth`: the thesis' full-state measurement (HIL_STATE_QUATERNION), `LPV_EST = 0`.
- `ekf`: the EKF2-like filter on IMU, baro, magnetometer and GPS, `LPV_EST = 1` (docs/estimation.md),
  with its settings (`ekf_config`), arithmetic (`ekf_core` readable, `ekf_fast` compiled with numba)
  and measurement models (`ekf_models`).

Pure: samples in, estimate out; no sockets, no clock.
"""
