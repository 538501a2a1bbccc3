"""Which test asserts each row of each msg_docs table: the table ``test_msg_docs.py`` reads.

``ROWS[page][table][row]`` = the tests (``file.py::test_name``) that assert what the row says.
A table is named by its first header cell (``#2`` for a page's second table of that header);
a row by the first cell's first `backticked` name when the cell starts with one, else by the
cell's text without backticks (the second cell's when the first is empty). ``EVERY_ROW``
names the tests that read a table from the page and check it row by row. The meta-test
checks that every row of every page is here, that each named test exists, asserts, and names
the row (``NEEDLES`` when the row's key is not what its tests spell).
"""

from __future__ import annotations

QOS = ("test_topic_qos.py::test_every_publisher_offers_the_documented_reliability_and_durability", "test_topic_qos.py::test_a_launch_file_records_the_documented_qos")
TELEMETRY = ("test_node_contract.py::test_telemetry_before_release_is_at_rest_and_ambient", "test_node_contract.py::test_launch_telemetry_is_the_models_sample_at_its_physics_stamp")

ROWS: dict[str, dict[str, dict[str, tuple[str, ...]]]] = {
    "topics.md": {
        "topic": {
            "~/state": (*QOS, "test_node.py::test_late_subscriber_gets_state_and_launch_speed", "test_node.py::test_full_launch_through_services"),
            "~/uav/odometry": (*QOS, "test_uav_topics.py::test_the_outlet_publishes_both_for_a_listener_or_a_logger_only", "test_uav_topics.py::test_the_body_axes_point_along_the_flight_path"),
            "~/uav/fix": (*QOS, "test_uav_topics.py::test_the_outlet_publishes_both_for_a_listener_or_a_logger_only", "test_uav_topics.py::test_the_fix_is_the_wgs84_position"),
            "~/transitions": (*QOS, "test_transitions.py::test_transitions_topic_carries_every_change_also_to_a_late_subscriber"),
            "~/joint_states": (*QOS, *TELEMETRY, "test_node.py::test_full_launch_through_services"),
            "~/pressure": (*QOS, *TELEMETRY, "test_topic_qos.py::test_the_pressure_rises_linearly_while_charging", "test_node_faults.py::test_pressure_sensor_noisy_dropout_stuck_change_only_what_is_published"),
            "~/temperature": (*QOS, *TELEMETRY),
            "~/trolley_accel": (*QOS, "test_node_contract.py::test_launch_telemetry_is_the_models_sample_at_its_physics_stamp"),
            "~/piston_accel": (*QOS, "test_node_contract.py::test_launch_telemetry_is_the_models_sample_at_its_physics_stamp"),
            "~/cable_angle": (*QOS, "test_node_contract.py::test_launch_telemetry_is_the_models_sample_at_its_physics_stamp"),
            "~/uav_aero": (*QOS, *TELEMETRY),
            "~/launch_speed": (*QOS, "test_node.py::test_late_subscriber_gets_state_and_launch_speed", "test_node_contract.py::test_launch_telemetry_is_the_models_sample_at_its_physics_stamp"),
            "~/launch_report": (*QOS, "test_node_contract.py::test_launch_telemetry_is_the_models_sample_at_its_physics_stamp", "test_node_contract.py::test_launch_report_warns_when_t_max_passes_unsettled"),
            "~/predicted_launch": (*QOS, "test_node_contract.py::test_predicted_launch_carries_the_documented_values", "test_node_contract.py::test_arm_is_refused_without_a_separation_within_t_max"),
            "~/markers": (*QOS, "test_doc_figures.py::test_markers_30_hz_while_the_physics_runs_and_1_hz_at_rest", "test_doc_figures.py::test_markers_never_more_than_one_per_telemetry_round", "test_markers.py::test_node_publishes_and_logs_markers"),
            "/diagnostics": (*QOS, "test_node_contract.py::test_diagnostics_statuses_and_rate_as_documented"),
            "/clock": (*QOS, "test_node.py::test_time_scale_runs_faster_and_publishes_clock", "test_node.py::test_refused_commands"),
        },
        "ns / id": {
            name: ("test_markers.py::test_shapes_follow_the_parameters_and_the_launch", "test_markers.py::test_direct_cdr_is_what_rclpy_reads")
            for name in ("guides", "pulley", "cable", "trolley", "cylinder", "piston")
        }
        | {"uav": ("test_markers.py::test_uav_rides_the_trolley_then_flies_on_then_goes", "test_markers.py::test_direct_cdr_is_what_rclpy_reads")},
    },
    "services.md": {
        "service": {
            name: ("test_hardening.py::test_every_service_in_every_state_follows_the_documented_table", *tests)
            for name, tests in {
                "~/arm": ("test_node.py::test_refused_commands", "test_node.py::test_full_launch_through_services"),
                "~/release": ("test_node.py::test_full_launch_through_services", "test_node.py::test_refused_in_armed_launching_launched"),
                "~/abort": ("test_node.py::test_refused_commands", "test_state_machine.py::test_abort_refusal_says_why_in_each_state"),
                "~/reset": ("test_node_contract.py::test_reset_vents_and_holds_nothing", "test_node.py::test_refused_in_armed_launching_launched"),
                "~/clear_fault": ("test_node_faults.py::test_valve_stuck_closed_times_out_into_fault_and_clear_fault_waits_for_the_repair",),
            }.items()
        },
    },
    "state_machine.md": {
        "state": {
            "SAFE": ("test_node.py::test_refused_commands", "test_node.py::test_parameter_validation"),
            "CHARGING": ("test_node.py::test_refused_commands", "test_charging.py::test_pressure_rises_as_the_mass_balance_says_then_holds"),
            "ARMED": ("test_node.py::test_full_launch_through_services",),
            "LAUNCHING": ("test_node.py::test_full_launch_through_services",),
            "BRAKING": ("test_node.py::test_refused_in_armed_launching_launched",),
            "LAUNCHED": ("test_node_contract.py::test_launch_report_warns_when_t_max_passes_unsettled", "test_node.py::test_refused_in_armed_launching_launched"),
            "FAULT": ("test_state_machine.py::test_fault_from_anywhere", "test_node_faults.py::test_valve_stuck_closed_times_out_into_fault_and_clear_fault_waits_for_the_repair"),
        },
    },
    "faults.md": {
        "parameter": {
            "fault.piston_gap": ("test_node_faults.py::test_piston_gap_leaks_from_the_next_launch",),
            "fault.valve_stuck_closed": ("test_node_faults.py::test_valve_stuck_closed_times_out_into_fault_and_clear_fault_waits_for_the_repair",),
            "fault.compressor_flow_factor": ("test_node_faults.py::test_dead_compressor_times_out_and_a_slow_one_still_charges",),
            "fault.lock_release_fails": ("test_node_faults.py::test_lock_release_fails_goes_to_fault_after_the_timeout_without_motion",),
            "fault.pressure_sensor": ("test_node_faults.py::test_pressure_sensor_noisy_dropout_stuck_change_only_what_is_published", "test_faults.py::test_sensor_modes"),
            "fault.cable_break_at": ("test_node_faults.py::test_cable_break_faults_with_the_travel_and_no_launch_speed",),
            "fault.uav_hang_up": ("test_node_faults.py::test_uav_hang_up_faults_without_a_takeoff",),
        },
    },
    "mavlink.md": {
        "name": {
            "mavlink.enabled": ("test_mavlink_link.py::test_plugin_is_registered_with_its_parameters", "test_mavlink_link.py::test_disabled_opens_nothing"),
            "mavlink.url": ("test_mavlink_link.py::test_plugin_is_registered_with_its_parameters", "test_mavlink_link.py::test_bad_parameters_are_named"),
            "mavlink.system_id": ("test_mavlink_link.py::test_plugin_is_registered_with_its_parameters", "test_mavlink_commands.py::test_system_and_component_ids_are_ours"),
            "mavlink.component_id": ("test_mavlink_link.py::test_plugin_is_registered_with_its_parameters", "test_mavlink_commands.py::test_system_and_component_ids_are_ours"),
            "mavlink.signing_key_file": ("test_mavlink_link.py::test_plugin_is_registered_with_its_parameters", "test_mavlink_health.py::test_signing_both_ways"),
            "mavlink.vfr_hud_rate": ("test_mavlink_link.py::test_plugin_is_registered_with_its_parameters", "test_mavlink_link.py::test_vfr_hud_rate_follows_the_parameter"),
        },
        "form": {
            "udpout:HOST:PORT": ("test_mavlink_transport.py::test_url_forms", "test_mavlink_transport.py::test_udpout_to_nobody_then_gcs_appears"),
            "udpin:HOST:PORT": ("test_mavlink_transport.py::test_url_forms", "test_mavlink_health.py::test_udpin_peer_silent_for_10_s_is_dropped", "test_mavlink_health.py::test_udpin_peers_capped_the_longest_silent_replaced"),
            "tcp:HOST:PORT": ("test_mavlink_transport.py::test_url_forms", "test_mavlink_transport.py::test_tcp_refused_then_listener_appears_and_goes_away"),
            "tcpin:HOST:PORT": ("test_mavlink_transport.py::test_url_forms", "test_mavlink_transport.py::test_tcpin_a_newer_connection_replaces_the_older"),
            "/dev/NAME[,BAUD]": ("test_mavlink_transport.py::test_url_forms", "test_mavlink_transport.py::test_missing_serial_device_is_retried_not_fatal"),
        },
        "message": {
            "HEARTBEAT": ("test_mavlink_link.py::test_heartbeat_rate_and_content", "test_mavlink_link.py::test_heartbeat_poweroff_at_shutdown", "test_mavlink_link.py::test_heartbeat_and_landed_state_at_once_on_every_state_change"),
            "EXTENDED_SYS_STATE": ("test_mavlink_link.py::test_heartbeat_and_landed_state_at_once_on_every_state_change", "test_mavlink_link.py::test_full_launch_over_mavlink"),
            "VFR_HUD": ("test_mavlink_link.py::test_vfr_hud_rate_follows_the_parameter", "test_mavlink_link.py::test_release_hud_has_full_throttle_with_the_launching_heartbeat", "test_mavlink_link.py::test_vfr_hud_alt_and_climb_on_inclined_guides", "test_mavlink_link.py::test_hud_never_shows_the_trolley_alone_as_the_uav"),
            "NAMED_VALUE_FLOAT": ("test_mavlink_link.py::test_full_launch_over_mavlink", "test_mavlink_node.py::test_launch_commanded_over_mavlink_matches_launch_speed_topic"),
            "STATUSTEXT": ("test_mavlink_link.py::test_statustext_chunks_up_to_200_chars_and_terminates_a_full_last_chunk", "test_mavlink_link.py::test_fault_and_long_reason_statustext"),
            "COMMAND_ACK": ("test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state",),
            "AUTOPILOT_VERSION": ("test_mavlink_commands.py::test_autopilot_version_encodes_the_package_version", "test_mavlink_commands.py::test_flight_sw_version_of_other_versions"),
            "PARAM_VALUE": ("test_mavlink_commands.py::test_ground_station_setup_as_qgroundcontrol_asks", "test_mavlink_commands.py::test_system_and_component_ids_are_ours"),
            "MISSION_COUNT": ("test_mavlink_commands.py::test_ground_station_setup_as_qgroundcontrol_asks",),
            "SYS_STATUS": ("test_mavlink_telemetry.py::test_sys_status_sensors_and_the_prearm_bit", "test_mavlink_telemetry.py::test_streams_at_px4_normal_rates_and_nothing_without_a_vehicle"),
            "GPS_RAW_INT": ("test_mavlink_telemetry.py::test_field_values_follow_the_vehicle_state",),
            "GLOBAL_POSITION_INT": ("test_mavlink_telemetry.py::test_field_values_follow_the_vehicle_state",),
            "HOME_POSITION": ("test_mavlink_telemetry.py::test_home_on_request_and_before_any_vehicle", "test_mavlink_telemetry.py::test_field_values_follow_the_vehicle_state"),
            "ATTITUDE": ("test_mavlink_telemetry.py::test_field_values_follow_the_vehicle_state",),
            "BATTERY_STATUS": ("test_mavlink_telemetry.py::test_field_values_follow_the_vehicle_state",),
            "MESSAGE_INTERVAL": ("test_mavlink_telemetry.py::test_set_message_interval_rate_off_default_and_refusals",),
        },
        "phase": {
            "on_trolley": ("test_vehicle.py::test_on_the_trolley_position_velocity_attitude_follow_the_guides", "test_vehicle.py::test_reset_puts_the_uav_back_on_the_trolley"),
            "climb_out": ("test_vehicle.py::test_climb_out_follows_the_stepper_then_loiters_level_on_a_continuous_circle",),
            "loiter": ("test_vehicle.py::test_climb_out_follows_the_stepper_then_loiters_level_on_a_continuous_circle",),
            "on_ground": ("test_vehicle.py::test_a_launch_too_slow_ends_on_the_ground_not_in_a_loiter", "test_mavlink_telemetry.py::test_a_climb_out_that_ends_on_the_ground_lands_the_vehicle"),
            "released": ("test_vehicle.py::test_fly_out_off_stays_at_the_separation_point_with_the_launch_speed",),
        },
        "event": {
            "separation (the takeoff-speed event, right after LAUNCH_SPD)": ("test_mavlink_link.py::test_full_launch_over_mavlink", "test_mavlink_node.py::test_launch_commanded_over_mavlink_matches_launch_speed_topic"),
            "arm accepted (the prediction)": ("test_mavlink_link.py::test_full_launch_over_mavlink",),
            "a command accepted (any source: ROS service or MAVLink)": ("test_mavlink_commands.py::test_command_statustext_severity_per_command",),
            "a command refused (any source)": ("test_mavlink_commands.py::test_command_statustext_severity_per_command", "test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state"),
            "ARM_DISARM": ("test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state",),
            "a fault (on_fault)": ("test_mavlink_link.py::test_fault_and_long_reason_statustext",),
            "an injected fault switched on, and at each arm while it is on (on_fault, msg_docs/faults.md)": ("test_mavlink_node.py::test_launch_commanded_over_mavlink_matches_launch_speed_topic", "test_node_faults.py::test_faults_reach_mavlink_statustext_and_the_launch_log"),
        },
        "message#2": {
            "MAV_CMD_REQUEST_MESSAGE (512) param1 = 242 HOME_POSITION, 24 GPS_RAW_INT, 33 GLOBAL_POSITION_INT, 30 ATTITUDE, 1 SYS_STATUS, 147 BATTERY_STATUS, 74 VFR_HUD, 245 EXTENDED_SYS_STATE, 0 HEARTBEAT": ("test_mavlink_telemetry.py::test_home_on_request_and_before_any_vehicle",),
            "MAV_CMD_GET_HOME_POSITION (410)": ("test_mavlink_telemetry.py::test_home_on_request_and_before_any_vehicle",),
            "MAV_CMD_SET_MESSAGE_INTERVAL (511) param1 = message id, param2 = interval µs": ("test_mavlink_telemetry.py::test_set_message_interval_rate_off_default_and_refusals",),
            "MAV_CMD_GET_MESSAGE_INTERVAL (510) param1 = message id": ("test_mavlink_telemetry.py::test_set_message_interval_rate_off_default_and_refusals",),
            "COMMAND_LONG": ("test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state", "test_mavlink_commands.py::test_command_int_broadcast_force_and_unsupported_commands"),
            "MAV_CMD_COMPONENT_ARM_DISARM, param1 = 0": ("test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state",),
            "MAV_CMD_COMPONENT_ARM_DISARM, other param1": ("test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state",),
            "MAV_CMD_NAV_TAKEOFF (22), params ignored": ("test_mavlink_commands.py::test_arm_abort_takeoff_acks_in_each_state",),
            "MAV_CMD_REQUEST_MESSAGE param1 = 148, MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES": ("test_mavlink_commands.py::test_autopilot_version_encodes_the_package_version", "test_mavlink_commands.py::test_ground_station_setup_as_qgroundcontrol_asks"),
            "any other command (e.g. MAV_CMD_REQUEST_MESSAGE for other messages)": ("test_mavlink_commands.py::test_command_int_broadcast_force_and_unsupported_commands",),
            "PARAM_REQUEST_LIST": ("test_mavlink_commands.py::test_ground_station_setup_as_qgroundcontrol_asks", "test_mavlink_commands.py::test_system_and_component_ids_are_ours"),
            "MISSION_REQUEST_LIST": ("test_mavlink_commands.py::test_ground_station_setup_as_qgroundcontrol_asks",),
            "HEARTBEAT": ("test_mavlink_health.py::test_gcs_presence_in_diagnostics",),
        },
        "level": {
            "OK": ("test_mavlink_health.py::test_udpin_junk_or_a_corrupted_frame_makes_no_peer", "test_mavlink_transport.py::test_tcp_refused_then_listener_appears_and_goes_away"),
            "WARN": ("test_mavlink_health.py::test_signing_rejection_warns_for_10_s_then_clears", "test_mavlink_health.py::test_udpin_junk_or_a_corrupted_frame_makes_no_peer", "test_mavlink_transport.py::test_tcpin_a_newer_connection_replaces_the_older"),
            "ERROR": ("test_mavlink_transport.py::test_reconnect_backoff_doubles_from_a_quarter_second_to_4_s", "test_mavlink_transport.py::test_missing_serial_device_is_retried_not_fatal"),
        },
    },
    "log_format.md": {
        "parameter": {
            "log.directory": ("test_launch_log.py::test_parameters_contract", "test_log_files.py::test_ros_home_moves_the_default_directory"),
            "log.enabled": ("test_launch_log.py::test_parameters_contract", "test_launch_log.py::test_disabled_writes_nothing"),
            "log.max_files": ("test_launch_log.py::test_parameters_contract", "test_log_files.py::test_max_files_rotation_removes_the_oldest"),
            "log.compression": ("test_launch_file.py::test_compression_parameter_is_validated", "test_launch_file.py::test_chunk_compression_reads_back_the_same"),
        },
        "channel": {
            "every topic the node publishes (msg_docs/topics.md: /catapult/state, /catapult/joint_states, /catapult/pressure, ..., /diagnostics, /clock when time_scale != 1)": (
                "test_launch_log_node.py::test_live_launch_to_mcap_decodes_to_what_subscribers_received",
                "test_topic_qos.py::test_a_launch_file_records_the_documented_qos",
            ),
            "<namespace>/<node>/physics": ("test_launch_log.py::test_physics_channel_has_every_step_exactly",),
            "<namespace>/<node>/mavlink": ("test_mavlink_record.py::test_frames_sent_and_received_are_in_the_log",),
        },
        "name": {
            "rosbag2": ("test_launch_log.py::test_metadata_record_has_parameters_version_and_result",),
            "catapult_twin/arm": ("test_log_format_stream.py::test_the_arm_and_closing_records_have_the_documented_keys", "test_log_format_stream.py::test_a_salvaged_record_has_what_the_logged_messages_give"),
            "catapult_twin": (
                "test_launch_log.py::test_metadata_record_has_parameters_version_and_result",
                "test_log_format_stream.py::test_the_arm_and_closing_records_have_the_documented_keys",
                "test_log_format_stream.py::test_a_salvaged_record_has_what_the_logged_messages_give",
                "test_log_salvage.py::test_a_crash_ends_the_open_launch_as_crashed_a_signal_as_shutdown",
            ),
        },
    },
}

#: (page, table) -> the tests that read that table from the page and check every row of it.
EVERY_ROW: dict[tuple[str, str], tuple[str, ...]] = {
    **{
        ("parameters.md", table): (
            "test_node_contract.py::test_every_parameter_row_default_range_and_when_settable",
            "test_msg_docs.py::test_parameters_page_lists_every_key_with_unit_default_range",
        )
        for table in ("name", "name#2", "name#3", "name#4")  # physics keys, node keys, fault.*, plug-in keys
    },
    ("state_machine.md", "state \\ command"): ("test_hardening.py::test_every_service_in_every_state_follows_the_documented_table",),
    ("mavlink.md", "twin state"): ("test_mavlink_link.py::test_mode_names_in_mavproxy_and_qgroundcontrol_as_documented",),
    ("mavlink.md", "name"): ("test_doc_tables.py::test_the_mavlink_parameter_table_is_what_the_plugin_declares",),
    ("mavlink.md", "stream"): ("test_mavlink_telemetry.py::test_the_documented_stream_table_is_px4_normal_mode_and_the_ids_are_mavlinks",),
    ("log_format.md", "parameter"): ("test_doc_tables.py::test_the_log_parameter_table_is_what_the_plugin_declares",),
}

#: (page, table) -> why its rows are not promises a test can hold the code to.
NOT_PROMISES: dict[tuple[str, str], str] = {
    ("log_format.md", "`log.compression`"): "measured sizes and CPU of bench/bench_log.py on one host, a record of a benchmark run",
}

#: (page, row) -> what the tests of that row spell (default: the row's key, ``~/`` dropped).
NEEDLES: dict[tuple[str, str], str] = {
    ("topics.md", "~/markers"): "markers",  # the rate is judged on the markers mixin itself (test_doc_figures.py)
    ("mavlink.md", "udpin:HOST:PORT"): "udpin",
    ("mavlink.md", "MAV_CMD_REQUEST_MESSAGE (512) param1 = 242 HOME_POSITION, 24 GPS_RAW_INT, 33 GLOBAL_POSITION_INT, 30 ATTITUDE, 1 SYS_STATUS, 147 BATTERY_STATUS, 74 VFR_HUD, 245 EXTENDED_SYS_STATE, 0 HEARTBEAT"): "MAV_CMD_REQUEST_MESSAGE",
    ("mavlink.md", "MAV_CMD_GET_HOME_POSITION (410)"): "MAV_CMD_GET_HOME_POSITION",
    ("mavlink.md", "MAV_CMD_SET_MESSAGE_INTERVAL (511) param1 = message id, param2 = interval µs"): "MAV_CMD_SET_MESSAGE_INTERVAL",
    ("mavlink.md", "MAV_CMD_GET_MESSAGE_INTERVAL (510) param1 = message id"): "MAV_CMD_GET_MESSAGE_INTERVAL",
    ("mavlink.md", "PARAM_REQUEST_LIST"): "param_request",
    ("mavlink.md", "OK"): "level",
    ("mavlink.md", "WARN"): "level",
    ("mavlink.md", "ERROR"): "level",
    ("faults.md", "fault.pressure_sensor"): "stuck",
    ("mavlink.md", "tcp:HOST:PORT"): "tcp:",
    ("mavlink.md", "tcpin:HOST:PORT"): "tcpin",
    ("mavlink.md", "udpout:HOST:PORT"): "udpout",
    ("mavlink.md", "/dev/NAME[,BAUD]"): "/dev/",
    ("mavlink.md", "separation (the takeoff-speed event, right after LAUNCH_SPD)"): "Launch: takeoff",
    ("mavlink.md", "arm accepted (the prediction)"): "predicted",
    ("mavlink.md", "a command accepted (any source: ROS service or MAVLink)"): "SEVERITY",
    ("mavlink.md", "a command refused (any source)"): "refused",
    ("mavlink.md", "ARM_DISARM"): "ARM_DISARM refused",
    ("mavlink.md", "a fault (on_fault)"): "on_fault",
    ("mavlink.md", "an injected fault switched on, and at each arm while it is on (on_fault, msg_docs/faults.md)"): "injected",
    ("mavlink.md", "MAV_CMD_COMPONENT_ARM_DISARM, param1 = 0"): "ARM_DISARM",
    ("mavlink.md", "MAV_CMD_COMPONENT_ARM_DISARM, other param1"): "ARM_DISARM",
    ("mavlink.md", "MAV_CMD_NAV_TAKEOFF (22), params ignored"): "NAV_TAKEOFF",
    ("mavlink.md", "MAV_CMD_REQUEST_MESSAGE param1 = 148, MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES"): "AUTOPILOT_VERSION",
    ("mavlink.md", "any other command (e.g. MAV_CMD_REQUEST_MESSAGE for other messages)"): "UNSUPPORTED",
    ("log_format.md", "every topic the node publishes (msg_docs/topics.md: /catapult/state, /catapult/joint_states, /catapult/pressure, ..., /diagnostics, /clock when time_scale != 1)"): "/catapult/",
    ("log_format.md", "<namespace>/<node>/physics"): "physics",
    ("log_format.md", "<namespace>/<node>/mavlink"): "mavlink",
}
