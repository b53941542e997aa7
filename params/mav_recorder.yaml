# mav_recorder parameters (ROS 2 parameter file). Values shown are the defaults.
# Use: mav_recorder --ros-args --params-file params/mav_recorder.yaml -p output:=run.mcap
/**/mav_recorder:
  ros__parameters:
    output: ""                # the MCAP file to write (required; an existing file is replaced)
    topics: all               # all (every topic discovered, as it appears) or names: /clock,/mav_0/odom
    queue: 10000              # samples waiting for the disk; beyond it samples are dropped and counted
    flush_every_s: 1.0        # end a chunk this often (wall clock): a killed recorder's file reads up to the last one
