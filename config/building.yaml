# Reference building for building_vibration: a 150 m tower on a raft foundation.
#
# Every value is SI unless written "<number> <unit>"; the soil values are the paper's own
# (assumption 5, sandy clay) in its technical units and are converted once, on loading.
# Override any key from the command line, e.g. `--set building.c=200`.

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
