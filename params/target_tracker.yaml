# target_tracker parameters (ROS 2 parameter file). Values shown are the defaults: all effects off,
# so every broadcast equals the ground truth.
/**/target_tracker:
  ros__parameters:
    rate_hz: 0.0              # broadcasts per second of sim time; 0 = one per ground-truth message (every step)
    noise_std_gu: 0.0         # Gaussian noise on each axis, standard deviation in GU
    latency_s: 0.0            # broadcast the truth of this many seconds (sim time) ago
    dropout_probability: 0.0  # probability that a broadcast is not sent, 0..1
    seed: 0                   # seed of the noise and dropout generator (ChaCha8)
