# Parameters of the excitation node (ros2 run building_vibration excitation --ros-args
# --params-file config/excitation.yaml).  The physical scenario (wind, ground motion)
# comes from the building YAML (building_config; empty = the reference building).
/**:  # any node name and namespace (a key 'excitation:' is ignored under a namespace)
  ros__parameters:
    # rate, wind and earthquake default to the building YAML's excitation: section,
    # so that one file sets the scenario for all three nodes; set them here to override.
    building_config: ""        # building YAML, as the CLI's --config
    overrides: [""]            # section.key=value, as the CLI's --set
    real_time_factor: 1.0      # simulated s per wall s; not 1: /clock + use_sim_time
    seed: 0                    # random generator seed
    duration: 0.0              # s of simulated time to stream; 0 = until stopped
    input_csv: ""              # replay a t,Uz,dUz,Uy,dUy,W,Mw CSV instead
    wait_for_subscribers: 1    # start when this many excitation subscribers match
    wait_timeout: 30.0         # s
    prefetch: 10.0             # s of wind generated ahead
    diagnostics_period: 1.0    # s
