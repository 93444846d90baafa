# Parameters of the simulator node.
/**:  # any node name and namespace (a key 'simulator:' is ignored under a namespace)
  ros__parameters:
    # rate, wind and earthquake default to the building YAML's excitation: section,
    # so that one file sets the scenario for all three nodes; set them here to override.
    building_config: ""        # building YAML (same file as the excitation node's)
    overrides: [""]            # section.key=value
    free_vibration: false      # integrate free vibration from initial_state instead
    initial_state: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # q [m, rad], q' [m/s, rad/s]
    duration: 0.0              # s of free vibration; 0 = until stopped
    diagnostics_period: 1.0    # s
