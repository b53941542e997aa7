# mav_sim parameters (ROS 2 parameter file). Values shown are the defaults.
# Use: mav_sim --ros-args --params-file params/mav_sim.yaml
/**/mav_sim:
  ros__parameters:
    mode: lockstep            # lockstep | realtime
    rate_hz: 50.0             # real-time step rate, Hz; also sim time per step = 1 / rate_hz in both modes
    lockstep_timeout_ms: 1000 # lockstep: wait this long for a step's commands, then fly the missing MAVs straight
    resend_ms: 50             # lockstep: re-send the state to MAVs that have not answered, every this many ms
    dropout_steps: 3          # lockstep: after this many missed steps in a row, stop waiting for that MAV
    episodes: 1               # episodes to run, then exit; 0 = run forever
    seed: 1                   # seed of episode 0; episode i uses seed + i (as mav-evolve episode --seed)
    team_size: 4              # MAVs (topics /mav_0 .. /mav_{N-1})
    settings_file: ""         # scenario settings or evolution config YAML; "" = the paper's scenario
    markers_every: 10         # lockstep: publish /sim/markers every this many steps (and at episode ends)
    startup_wait_s: 10.0      # wait up to this long for every /mav_N/cmd publisher before episode 0, and for each MAV's very first command
    world_file: ""            # world file (buildings) replacing the settings' world; "" = the settings' world
    publish_sonar: true       # publish /mav_N/sonar_0..8 (sensor_msgs/Range) every step and their frames on /tf_static
    wait_for_readers: 0       # before episode 0, wait (up to startup_wait_s) until every topic of the sim has this many matched readers (mavteam run --record: 1)
