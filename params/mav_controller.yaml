# mav_controller parameters (ROS 2 parameter file), for every /mav_N/mav_controller.
# Values shown are the defaults.
/**/mav_controller:
  ros__parameters:
    genome_file: params/genomes/default.genome.json  # genome to fly; settable at run time (validated first)
    genome_dirs: []           # where genome_file may lie; [] = params/genomes and the start-up genome's folder
    mav_id: -1                # MAV index; -1 = from the namespace /mav_N
    settings_file: ""         # scenario settings (for the Table II reading); "" = the paper's scenario
    wait_for_target: true     # answer a step only once the target broadcast for it has arrived
    target_timeout_ms: 500    # ... or after this long, with the latest broadcast (within an episode the target
                              # does not move, so only an episode's first step can be affected)
