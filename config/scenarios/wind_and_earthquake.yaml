# Scenario: Wind and a stationary stochastic earthquake together.
#
# The reference building, then every excitation key with its value (SI unless a
# unit is written; null = not given, derived), its unit and meaning.  Use it with
# --config (CLI) or building_config:=<this file> (nodes).  Written by
# `python -m building_vibration.scenarios` from the configuration schema.


building:
  a: 40.0            # m, plan width across the wind (out of plane): a slender 150 m tower
  b: 40.0            # m, plan depth along the wind; slenderness c/b = 3.75
  c: 150.0           # m, height (H = c in the wind profile)
  density_ratio: 0.1 # -, rho_2 = rho_1 / 10 (paper assumption 9): 250 kg/m^3, typical
                     #    of the smeared mass of an office tower (about 200-300 kg/m^3)

foundation:
  a_F: 60.0          # m, raft width across the wind (10 m overhang on each side)
  e: 60.0            # m, raft length along the wind
  d: 4.0             # m, raft thickness (a thick mat for a 150 m tower)
  rho_1: 2500.0      # kg/m^3, reinforced concrete

soil:
  unit_weight: 1200 kp/m^3   # paper, assumption 5(a)
  E_d: 30.6e6 kp/m^2         # paper, assumption 5(b) (the paper prints kp/m^3; a modulus is kp/m^2)
  v_S: 500 m/s               # paper, assumption 5(c) (Lorenz 1955); equals sqrt(E_d / rho_S)
  poisson: 0.35              # -, not in the paper: a usual value for a sandy clay
  model: richart_circular    # Richart, Hall & Woods (1970) half-space impedances

connection:
  model: sway_target         # k_V, k_H, r_V, r_H derived from the fixed-base sway mode
  sway_frequency: 0.3        # Hz, ~ 46 / H for a 150 m tower (a common empirical rule)
  sway_damping_ratio: 0.02   # -, 2 % structural damping of a concrete tower in service
  shear_frequency_ratio: 4.0 # -, sqrt(2 k_H / m2) over the sway frequency

excitation:
  wind:                      true             # stream the turbulent wind force W and moment M_W
  earthquake:                true             # stream the earthquake ground motion Uz, Uy
  rate:                      200.0            # Hz, sample rate of the excitation stream

wind:
  mean_speed:                30.0             # m/s, mean wind speed U(H) at the top, H = c
  alpha:                     0.16             # power-law profile exponent (0.16 open country, 0.28 suburbs, 0.40 city centre)
  spectrum:                  davenport        # turbulence spectrum: davenport (height-independent, paper assumption 12) or kaimal (davenport, kaimal)
  surface_drag:              0.005            # Davenport surface drag coefficient kappa (0.005 open country, 0.015-0.02 suburbs)
  roughness_length:          0.05             # m, terrain roughness length z0 (Kaimal friction velocity)
  coherence_decay:           10.0             # Davenport coherence decay C_z
  heights:                   0                # number N of strips of the wind field (generated only with the quadratic term); 0: the fewest of 10, 20, 40, 80, 160 whose loads are within 1 % of the converged integrals over the height from 0.003 Hz to the Nyquist frequency; up to 200 by the Cholesky factor of the strip coherence, above by the AR(1) chain along the height calibrated to the converged loads
  air_density:               1.25             # kg/m^3, air density rho
  pressure_coefficient:      1.3              # average load factor C_p of the building (paper assumption 11)
  include_mean:              false            # add the static mean wind load to W and M_W
  include_quadratic:         false            # add the quadratic turbulence term C_p rho/2 U'^2
  spectrum_kernel_duration:  600.0            # s, length of the turbulence-spectrum FIR kernels
  coherence_kernel_duration: 120.0            # s, length of the coherence FIR kernels
  load_kernel_duration:      1200.0           # s, length of the FIR kernel of the direct W, M_W generator (its spectra are within 0.13 % of the converged ones from 0.01 Hz up at 1200 s, 0.21 % from 0.003 Hz at 3600 s)

ground_motion:
  model:                     clough_penzien   # ground-motion spectrum: clough_penzien or kanai_tajimi (with a far high-pass so displacement stays finite) (clough_penzien, kanai_tajimi)
  soil:                      medium           # filter preset: firm (15 rad/s, 0.6), medium (10, 0.4) or soft (5, 0.2) (firm, medium, soft)
  omega_g:                   null             # rad/s, ground filter frequency (overrides the preset)
  zeta_g:                    null             # ground filter damping (overrides the preset)
  omega_f:                   null             # rad/s, Clough-Penzien high-pass frequency (overrides the preset)
  zeta_f:                    null             # Clough-Penzien high-pass damping (overrides the preset)
  pga:                       1.0              # m/s^2, target peak horizontal ground acceleration = peak_factor x RMS of the stationary acceleration
  s0:                        null             # m^2/s^3, two-sided white-noise intensity S0 of the horizontal motion (instead of pga)
  peak_factor:               3.0              # peak / RMS ratio used with pga
  vertical_ratio:            0.6666666666666666 # vertical / horizontal amplitude ratio
  envelope:                  stationary       # modulating function: stationary, jennings_housner_tsai or saragoni_hart (stationary, jennings_housner_tsai, saragoni_hart)
  start:                     0.0              # s, onset of the shaking
  rise:                      2.0              # s, Jennings-Housner-Tsai rise time t1
  plateau_end:               12.0             # s, Jennings-Housner-Tsai end of strong motion t2
  decay:                     0.3              # Hz, Jennings-Housner-Tsai decay rate c [1/s]
  sh_b:                      2.0              # Saragoni-Hart exponent b
  sh_c:                      0.25             # Hz, Saragoni-Hart decay rate c [1/s]
  record:                    null             # recorded accelerogram (.AT2 in g, or .csv of time [s], acceleration [m/s^2]) used instead of the stochastic model
  record_component:          horizontal       # direction the record drives (horizontal, vertical)
  record_scale:              1.0              # factor on the record
