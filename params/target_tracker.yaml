# target_tracker parameters (ROS 2 parameter file). Values shown are the defaults: each follows the
# sim's `fix` settings (published on /sim/settings), so the broadcast is the fix the offline path flies.
# Set one to override that field of the sim's fix (offline runs of the sim's settings then differ).
/**/target_tracker:
  ros__parameters:
    period_steps: 0            # a fix every this many steps; 0 = the sim's fix.period_steps
    latency_steps: -1          # a fix reaches the MAVs this many steps after it was taken; -1 = the sim's
    noise_std_gu: -1.0         # Gaussian noise of x and y, standard deviation in GU; -1 = the sim's
    dropout_probability: -1.0  # probability that a fix is lost (the last one is kept), 0..1; -1 = the sim's
