# Parameters of the excitation node (ros2 run building_vibration excitation --ros-args
# --params-file config/excitation.yaml).  The physical scenario (wind, ground motion)
# comes from the building YAML (building_config; empty = the reference building).
excitation:
  ros__parameters:
    building_config: ""        # building YAML, as the CLI's --config
    overrides: [""]            # section.key=value, as the CLI's --set
    rate: 200.0                # Hz, sample rate of the stream
    real_time_factor: 1.0      # simulated s per wall s; not 1: /clock + use_sim_time
    seed: 0                    # random generator seed
    duration: 0.0              # s of simulated time to stream; 0 = until stopped
    input_csv: ""              # replay a t,Uz,dUz,Uy,dUy,W,Mw CSV instead
    wind: true                 # stream the wind force and moment
    earthquake: false          # ground motion on (live)
    wait_for_subscribers: 1    # start when this many excitation subscribers match
    wait_timeout: 30.0         # s
    prefetch: 10.0             # s of wind generated ahead
    diagnostics_period: 1.0    # s
