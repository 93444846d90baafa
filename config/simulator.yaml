# Parameters of the simulator node.
simulator:
  ros__parameters:
    building_config: ""        # building YAML (same file as the excitation node's)
    overrides: [""]            # section.key=value
    rate: 200.0                # Hz, must equal the excitation rate
    free_vibration: false      # integrate free vibration from initial_state instead
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # q [m, rad], q' [m/s, rad/s]
    duration: 0.0              # s of free vibration; 0 = until stopped
    diagnostics_period: 1.0    # s
