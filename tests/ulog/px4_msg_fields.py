"""PX4's uORB message fields (msg/*.msg, the revision the registry follows), transcribed as
"type name" per field, constants left out: the independent data the registry is checked against."""

PX4_FIELDS = {
    "vehicle_attitude": "uint64 timestamp; uint64 timestamp_sample; float32[4] q; float32[4] delta_q_reset; "
                        "uint8 quat_reset_counter",
    "vehicle_attitude_setpoint": "uint64 timestamp; float32 roll_body; float32 pitch_body; float32 yaw_body; "
                                 "float32 yaw_sp_move_rate; float32[4] q_d; float32[3] thrust_body; "
                                 "bool reset_integral; bool fw_control_yaw_wheel",
    "vehicle_rates_setpoint": "uint64 timestamp; float32 roll; float32 pitch; float32 yaw; float32[3] thrust_body; "
                              "bool reset_integral",
    "vehicle_angular_velocity": "uint64 timestamp; uint64 timestamp_sample; float32[3] xyz; "
                                "float32[3] xyz_derivative; float32 dynamic_range",
    "vehicle_local_position": "uint64 timestamp; uint64 timestamp_sample; bool xy_valid; bool z_valid; "
                              "bool v_xy_valid; bool v_z_valid; float32 x; float32 y; float32 z; float32[2] delta_xy; "
                              "uint8 xy_reset_counter; float32 delta_z; uint8 z_reset_counter; float32 vx; float32 vy; "
                              "float32 vz; float32 z_deriv; float32[2] delta_vxy; uint8 vxy_reset_counter; "
                              "float32 delta_vz; uint8 vz_reset_counter; float32 ax; float32 ay; float32 az; "
                              "float32 heading; float32 heading_var; float32 unaided_heading; float32 delta_heading; "
                              "uint8 heading_reset_counter; bool heading_good_for_control; float32 tilt_var; "
                              "bool xy_global; bool z_global; uint64 ref_timestamp; float64 ref_lat; float64 ref_lon; "
                              "float32 ref_alt; float32 dist_bottom; float32 dist_bottom_var; bool dist_bottom_valid; "
                              "uint8 dist_bottom_sensor_bitfield; float32 eph; float32 epv; float32 evh; float32 evv; "
                              "bool dead_reckoning; float32 vxy_max; float32 vz_max; float32 hagl_min; float32 hagl_max",
    "vehicle_global_position": "uint64 timestamp; uint64 timestamp_sample; float64 lat; float64 lon; float32 alt; "
                               "float32 alt_ellipsoid; bool lat_lon_valid; bool alt_valid; bool alt_ellipsoid_valid; "
                               "float32 delta_alt; float32 delta_terrain; uint8 lat_lon_reset_counter; "
                               "uint8 alt_reset_counter; uint8 terrain_reset_counter; float32 eph; float32 epv; "
                               "float32 terrain_alt; bool terrain_alt_valid; bool dead_reckoning",
    "sensor_combined": "uint64 timestamp; float32[3] gyro_rad; uint32 gyro_integral_dt; "
                       "int32 accelerometer_timestamp_relative; float32[3] accelerometer_m_s2; "
                       "uint32 accelerometer_integral_dt; uint8 accelerometer_clipping; uint8 gyro_clipping; "
                       "uint8 accel_calibration_count; uint8 gyro_calibration_count",
    "actuator_motors": "uint64 timestamp; uint64 timestamp_sample; uint16 reversible_flags; float32[12] control",
    "actuator_outputs": "uint64 timestamp; uint32 noutputs; float32[16] output",
    "vehicle_status": "uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state; "
                      "uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp; "
                      "uint8 nav_state_user_intention; uint8 nav_state; uint8 executor_in_charge; "
                      "uint32 valid_nav_states_mask; uint32 can_set_nav_states_mask; uint16 failure_detector_status; "
                      "uint8 hil_state; uint8 vehicle_type; bool failsafe; bool failsafe_and_user_took_over; "
                      "uint8 failsafe_defer_state; bool emergency_declared; bool gcs_connection_lost; "
                      "uint8 gcs_connection_lost_counter; bool high_latency_data_link_lost; bool is_vtol; "
                      "bool is_vtol_tailsitter; bool in_transition_mode; bool in_transition_to_fw; uint8 system_type; "
                      "uint8 system_id; uint8 component_id; bool safety_button_available; bool safety_off; "
                      "bool power_input_valid; bool usb_connected; bool open_drone_id_system_present; "
                      "bool open_drone_id_system_healthy; bool parachute_system_present; bool parachute_system_healthy; "
                      "bool avoidance_system_required; bool avoidance_system_valid; bool rc_calibration_in_progress; "
                      "bool calibration_enabled; bool pre_flight_checks_pass",
    "trajectory_setpoint": "uint64 timestamp; float32[3] position; float32[3] velocity; float32[3] acceleration; "
                           "float32[3] jerk; float32 yaw; float32 yawspeed",
    "offboard_control_mode": "uint64 timestamp; bool position; bool velocity; bool acceleration; bool attitude; "
                             "bool body_rate; bool thrust_and_torque; bool direct_actuator",
    # the two EKF topics are logged as a documented subset of these
    "estimator_status": "uint64 timestamp; uint64 timestamp_sample; float32[3] output_tracking_error; "
                        "uint16 gps_check_fail_flags; uint64 control_mode_flags; uint32 filter_fault_flags; "
                        "float32 pos_horiz_accuracy; float32 pos_vert_accuracy; float32 hdg_test_ratio; "
                        "float32 vel_test_ratio; float32 pos_test_ratio; float32 hgt_test_ratio; float32 tas_test_ratio; "
                        "float32 hagl_test_ratio; float32 beta_test_ratio; uint16 solution_status_flags; "
                        "uint8 reset_count_vel_ne; uint8 reset_count_vel_d; uint8 reset_count_pos_ne; "
                        "uint8 reset_count_pod_d; uint8 reset_count_quat; float32 time_slip",
    "estimator_innovations": "uint64 timestamp; uint64 timestamp_sample; float32[2] gps_hvel; float32 gps_vvel; "
                             "float32[2] gps_hpos; float32 gps_vpos; float32[2] ev_hvel; float32 ev_vvel; "
                             "float32[2] ev_hpos; float32 ev_vpos; float32 rng_vpos; float32 baro_vpos; "
                             "float32[2] aux_hvel; float32 aux_vvel; float32[2] flow; float32[2] terr_flow; "
                             "float32 heading; float32[3] mag_field; float32[2] drag; float32 airspeed; float32 beta; "
                             "float32 hagl; float32 hagl_rate",
}
PX4_FIELDS["estimator_innovation_test_ratios"] = PX4_FIELDS["estimator_innovations"]
SUBSETS = {"estimator_status", "estimator_innovations", "estimator_innovation_test_ratios"}
MSG_TO_C = {"uint64": "uint64_t", "uint32": "uint32_t", "int32": "int32_t", "uint16": "uint16_t", "uint8": "uint8_t",
            "float32": "float", "float64": "double", "bool": "bool"}


def parse(spec: str) -> dict[str, tuple[str, int]]:
    """{name: (C type, array length)} of a "type name; ..." list."""
    out = {}
    for item in spec.split(";"):
        t, name = item.split()
        base, _, n = t.partition("[")
        out[name] = (MSG_TO_C[base], int(n.rstrip("]")) if n else 0)
    return out
