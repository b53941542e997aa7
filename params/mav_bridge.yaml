# mav_bridge parameters (ROS 2 parameter file). Values shown are the defaults.
# Use: mav_bridge --ros-args --params-file params/mav_bridge.yaml -p use_sim_time:=true
/**/mav_bridge:
  ros__parameters:
    address: 127.0.0.1:8765   # HOST:PORT the Foxglove WebSocket server listens on (open ws://HOST:PORT in the Foxglove app)
    topics: all               # all (every topic discovered, as it appears) or names: /tf,/sim/markers
