# One MAV's state at one step, compact: what its /mav_N/odom, /mav_N/status and /mav_N/sonar_k
# carry that a controller reads. An element of TeamState (docs/topics.md, "Team topics").
uint32 mav_id
# /mav_N/odom pose.pose: centre and attitude, map frame, GU.
geometry_msgs/Pose pose
# /mav_N/odom twist.twist.linear.x: forward speed, GU/s (0 once the MAV's test has ended).
float64 forward_speed
# /mav_N/status state (MavStatus.STATE_*) and energy_fu.
uint8 state
uint32 energy_fu
# /mav_N/sonar_0..8 range, GU (+inf: nothing within range): nine values while the MAV flies and the
# sim publishes sonar ranges, else none.
float32[] ranges
